"""Initial schema: accounts, benchmarks with versioned ground truth, submissions, results, files, quota.

Revision ID: 0001
Revises:
Create Date: 2026-12-14 17:18:42.915915
"""

from collections.abc import Sequence

import sqlalchemy as sa
from alembic import op

revision: str = "0001"
down_revision: str | None = None
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None


def upgrade() -> None:
    op.create_table(
        "benchmarks",
        sa.Column("id", sa.Integer(), nullable=False),
        sa.Column("name", sa.String(length=100), nullable=False),
        sa.Column("version", sa.String(length=50), nullable=False),
        sa.Column("description", sa.Text(), nullable=False),
        sa.Column("public_spec", sa.JSON(), nullable=False),
        sa.Column("created_at", sa.DateTime(timezone=True), nullable=False),
        sa.Column("updated_at", sa.DateTime(timezone=True), nullable=False),
        sa.PrimaryKeyConstraint("id", name=op.f("pk_benchmarks")),
        sa.UniqueConstraint("name", name=op.f("uq_benchmarks_name")),
    )
    op.create_table(
        "stored_files",
        sa.Column("id", sa.Integer(), nullable=False),
        sa.Column("kind", sa.String(length=32), nullable=False),
        sa.Column("filename", sa.String(length=255), nullable=False),
        sa.Column("media_type", sa.String(length=100), nullable=False),
        sa.Column("compression", sa.String(length=16), nullable=False),
        sa.Column("size_bytes", sa.BigInteger(), nullable=False),
        sa.Column("stored_bytes", sa.BigInteger(), nullable=False),
        sa.Column("sha256", sa.String(length=64), nullable=False),
        sa.Column("data", sa.LargeBinary(), nullable=False),
        sa.Column("created_at", sa.DateTime(timezone=True), nullable=False),
        sa.PrimaryKeyConstraint("id", name=op.f("pk_stored_files")),
    )
    with op.batch_alter_table("stored_files", schema=None) as batch_op:
        batch_op.create_index("ix_stored_files_kind_sha256", ["kind", "sha256"], unique=False)

    op.create_table(
        "users",
        sa.Column("id", sa.Integer(), nullable=False),
        sa.Column("name", sa.String(length=64), nullable=False),
        sa.Column("email", sa.String(length=255), nullable=False),
        sa.Column("password_hash", sa.String(length=255), nullable=False),
        sa.Column("role", sa.String(length=16), nullable=False),
        sa.Column("is_active", sa.Boolean(), nullable=False),
        sa.Column("created_at", sa.DateTime(timezone=True), nullable=False),
        sa.CheckConstraint("role IN ('user', 'admin')", name=op.f("ck_users_role")),
        sa.PrimaryKeyConstraint("id", name=op.f("pk_users")),
        sa.UniqueConstraint("email", name=op.f("uq_users_email")),
        sa.UniqueConstraint("name", name=op.f("uq_users_name")),
    )
    op.create_table(
        "api_tokens",
        sa.Column("id", sa.Integer(), nullable=False),
        sa.Column("user_id", sa.Integer(), nullable=False),
        sa.Column("name", sa.String(length=100), nullable=False),
        sa.Column("prefix", sa.String(length=16), nullable=False),
        sa.Column("token_hash", sa.String(length=64), nullable=False),
        sa.Column("created_at", sa.DateTime(timezone=True), nullable=False),
        sa.Column("expires_at", sa.DateTime(timezone=True), nullable=True),
        sa.Column("revoked_at", sa.DateTime(timezone=True), nullable=True),
        sa.Column("last_used_at", sa.DateTime(timezone=True), nullable=True),
        sa.ForeignKeyConstraint(
            ["user_id"], ["users.id"], name=op.f("fk_api_tokens_user_id_users"), ondelete="CASCADE"
        ),
        sa.PrimaryKeyConstraint("id", name=op.f("pk_api_tokens")),
        sa.UniqueConstraint("token_hash", name=op.f("uq_api_tokens_token_hash")),
    )
    with op.batch_alter_table("api_tokens", schema=None) as batch_op:
        batch_op.create_index(batch_op.f("ix_api_tokens_user_id"), ["user_id"], unique=False)

    op.create_table(
        "benchmark_sessions",
        sa.Column("id", sa.Integer(), nullable=False),
        sa.Column("benchmark_id", sa.Integer(), nullable=False),
        sa.Column("name", sa.String(length=200), nullable=False),
        sa.Column("location", sa.String(length=100), nullable=False),
        sa.Column("split", sa.String(length=16), nullable=False),
        sa.Column("role", sa.String(length=16), nullable=False),
        sa.Column("groundtruth_public", sa.Boolean(), nullable=False),
        sa.Column("n_frames", sa.Integer(), nullable=False),
        sa.Column("length_m", sa.Float(), nullable=False),
        sa.Column("duration_s", sa.Float(), nullable=False),
        sa.Column("facts", sa.JSON(), nullable=False),
        sa.Column("timestamps_file_id", sa.Integer(), nullable=True),
        sa.Column("odometry_file_id", sa.Integer(), nullable=True),
        sa.ForeignKeyConstraint(
            ["benchmark_id"],
            ["benchmarks.id"],
            name=op.f("fk_benchmark_sessions_benchmark_id_benchmarks"),
            ondelete="CASCADE",
        ),
        sa.ForeignKeyConstraint(
            ["odometry_file_id"],
            ["stored_files.id"],
            name=op.f("fk_benchmark_sessions_odometry_file_id_stored_files"),
        ),
        sa.ForeignKeyConstraint(
            ["timestamps_file_id"],
            ["stored_files.id"],
            name=op.f("fk_benchmark_sessions_timestamps_file_id_stored_files"),
        ),
        sa.PrimaryKeyConstraint("id", name=op.f("pk_benchmark_sessions")),
        sa.UniqueConstraint("benchmark_id", "name", name=op.f("uq_benchmark_sessions_benchmark_id_name")),
    )
    with op.batch_alter_table("benchmark_sessions", schema=None) as batch_op:
        batch_op.create_index(
            batch_op.f("ix_benchmark_sessions_benchmark_id"), ["benchmark_id"], unique=False
        )

    op.create_table(
        "ground_truth_versions",
        sa.Column("id", sa.Integer(), nullable=False),
        sa.Column("benchmark_id", sa.Integer(), nullable=False),
        sa.Column("number", sa.Integer(), nullable=False),
        sa.Column("content_hash", sa.String(length=64), nullable=False),
        sa.Column("created_at", sa.DateTime(timezone=True), nullable=False),
        sa.ForeignKeyConstraint(
            ["benchmark_id"],
            ["benchmarks.id"],
            name=op.f("fk_ground_truth_versions_benchmark_id_benchmarks"),
            ondelete="CASCADE",
        ),
        sa.PrimaryKeyConstraint("id", name=op.f("pk_ground_truth_versions")),
        sa.UniqueConstraint(
            "benchmark_id", "number", name=op.f("uq_ground_truth_versions_benchmark_id_number")
        ),
    )
    with op.batch_alter_table("ground_truth_versions", schema=None) as batch_op:
        batch_op.create_index(
            batch_op.f("ix_ground_truth_versions_benchmark_id"), ["benchmark_id"], unique=False
        )

    op.create_table(
        "methods",
        sa.Column("id", sa.Integer(), nullable=False),
        sa.Column("user_id", sa.Integer(), nullable=False),
        sa.Column("name", sa.String(length=100), nullable=False),
        sa.Column("setting", sa.String(length=100), nullable=False),
        sa.Column("description", sa.Text(), nullable=False),
        sa.Column("runtime_s", sa.Float(), nullable=True),
        sa.Column("hardware", sa.String(length=200), nullable=False),
        sa.Column("paper_url", sa.String(length=500), nullable=False),
        sa.Column("code_url", sa.String(length=500), nullable=False),
        sa.Column("created_at", sa.DateTime(timezone=True), nullable=False),
        sa.Column("updated_at", sa.DateTime(timezone=True), nullable=False),
        sa.ForeignKeyConstraint(
            ["user_id"], ["users.id"], name=op.f("fk_methods_user_id_users"), ondelete="CASCADE"
        ),
        sa.PrimaryKeyConstraint("id", name=op.f("pk_methods")),
        sa.UniqueConstraint("user_id", "name", name=op.f("uq_methods_user_id_name")),
    )
    with op.batch_alter_table("methods", schema=None) as batch_op:
        batch_op.create_index(batch_op.f("ix_methods_user_id"), ["user_id"], unique=False)

    op.create_table(
        "tracks",
        sa.Column("id", sa.Integer(), nullable=False),
        sa.Column("benchmark_id", sa.Integer(), nullable=False),
        sa.Column("name", sa.String(length=100), nullable=False),
        sa.Column("kind", sa.String(length=32), nullable=False),
        sa.Column("title", sa.String(length=200), nullable=False),
        sa.Column("spec", sa.JSON(), nullable=False),
        sa.Column("max_per_day", sa.Integer(), nullable=True),
        sa.Column("max_per_month", sa.Integer(), nullable=True),
        sa.Column("min_gap_s", sa.Float(), nullable=True),
        sa.Column("max_rejected_per_day", sa.Integer(), nullable=True),
        sa.CheckConstraint(
            "kind IN ('odometry', 'mapping', 'place-recognition')", name=op.f("ck_tracks_kind")
        ),
        sa.ForeignKeyConstraint(
            ["benchmark_id"],
            ["benchmarks.id"],
            name=op.f("fk_tracks_benchmark_id_benchmarks"),
            ondelete="CASCADE",
        ),
        sa.PrimaryKeyConstraint("id", name=op.f("pk_tracks")),
        sa.UniqueConstraint("benchmark_id", "name", name=op.f("uq_tracks_benchmark_id_name")),
    )
    with op.batch_alter_table("tracks", schema=None) as batch_op:
        batch_op.create_index(batch_op.f("ix_tracks_benchmark_id"), ["benchmark_id"], unique=False)

    op.create_table(
        "ground_truth_arrays",
        sa.Column("id", sa.Integer(), nullable=False),
        sa.Column("gt_version_id", sa.Integer(), nullable=False),
        sa.Column("session_id", sa.Integer(), nullable=False),
        sa.Column("file_id", sa.Integer(), nullable=False),
        sa.ForeignKeyConstraint(
            ["file_id"], ["stored_files.id"], name=op.f("fk_ground_truth_arrays_file_id_stored_files")
        ),
        sa.ForeignKeyConstraint(
            ["gt_version_id"],
            ["ground_truth_versions.id"],
            name=op.f("fk_ground_truth_arrays_gt_version_id_ground_truth_versions"),
            ondelete="CASCADE",
        ),
        sa.ForeignKeyConstraint(
            ["session_id"],
            ["benchmark_sessions.id"],
            name=op.f("fk_ground_truth_arrays_session_id_benchmark_sessions"),
            ondelete="CASCADE",
        ),
        sa.PrimaryKeyConstraint("id", name=op.f("pk_ground_truth_arrays")),
        sa.UniqueConstraint(
            "gt_version_id", "session_id", name=op.f("uq_ground_truth_arrays_gt_version_id_session_id")
        ),
    )
    with op.batch_alter_table("ground_truth_arrays", schema=None) as batch_op:
        batch_op.create_index(batch_op.f("ix_ground_truth_arrays_session_id"), ["session_id"], unique=False)

    op.create_table(
        "quota_counters",
        sa.Column("user_id", sa.Integer(), nullable=False),
        sa.Column("track_id", sa.Integer(), nullable=False),
        sa.Column("accepted_total", sa.Integer(), nullable=False),
        sa.Column("last_accepted_at", sa.DateTime(timezone=True), nullable=True),
        sa.ForeignKeyConstraint(
            ["track_id"], ["tracks.id"], name=op.f("fk_quota_counters_track_id_tracks"), ondelete="CASCADE"
        ),
        sa.ForeignKeyConstraint(
            ["user_id"], ["users.id"], name=op.f("fk_quota_counters_user_id_users"), ondelete="CASCADE"
        ),
        sa.PrimaryKeyConstraint("user_id", "track_id", name=op.f("pk_quota_counters")),
    )
    op.create_table(
        "submissions",
        sa.Column("id", sa.Integer(), nullable=False),
        sa.Column("user_id", sa.Integer(), nullable=False),
        sa.Column("method_id", sa.Integer(), nullable=False),
        sa.Column("track_id", sa.Integer(), nullable=False),
        sa.Column("status", sa.String(length=16), nullable=False),
        sa.Column("format", sa.String(length=16), nullable=False),
        sa.Column("description", sa.Text(), nullable=False),
        sa.Column("archive_file_id", sa.Integer(), nullable=False),
        sa.Column("archive_filename", sa.String(length=255), nullable=False),
        sa.Column("manifest", sa.JSON(), nullable=False),
        sa.Column("anonymous", sa.Boolean(), nullable=False),
        sa.Column("published", sa.Boolean(), nullable=False),
        sa.Column("hidden", sa.Boolean(), nullable=False),
        sa.Column("flagged", sa.Boolean(), nullable=False),
        sa.Column("verified", sa.Boolean(), nullable=False),
        sa.Column("is_baseline", sa.Boolean(), nullable=False),
        sa.Column("error", sa.Text(), nullable=True),
        sa.Column("attempts", sa.Integer(), nullable=False),
        sa.Column("worker_id", sa.String(length=200), nullable=True),
        sa.Column("lease_expires_at", sa.DateTime(timezone=True), nullable=True),
        sa.Column("created_at", sa.DateTime(timezone=True), nullable=False),
        sa.Column("queued_at", sa.DateTime(timezone=True), nullable=True),
        sa.Column("last_sent_at", sa.DateTime(timezone=True), nullable=True),
        sa.Column("started_at", sa.DateTime(timezone=True), nullable=True),
        sa.Column("finished_at", sa.DateTime(timezone=True), nullable=True),
        sa.Column("published_at", sa.DateTime(timezone=True), nullable=True),
        sa.Column("withdrawn_at", sa.DateTime(timezone=True), nullable=True),
        sa.Column("expires_at", sa.DateTime(timezone=True), nullable=True),
        sa.CheckConstraint(
            "status IN ('received', 'queued', 'running', 'scored', "
            "'rejected', 'failed', 'cancelled', 'withdrawn')",
            name=op.f("ck_submissions_status"),
        ),
        sa.ForeignKeyConstraint(
            ["archive_file_id"], ["stored_files.id"], name=op.f("fk_submissions_archive_file_id_stored_files")
        ),
        sa.ForeignKeyConstraint(
            ["method_id"], ["methods.id"], name=op.f("fk_submissions_method_id_methods"), ondelete="CASCADE"
        ),
        sa.ForeignKeyConstraint(
            ["track_id"], ["tracks.id"], name=op.f("fk_submissions_track_id_tracks"), ondelete="CASCADE"
        ),
        sa.ForeignKeyConstraint(
            ["user_id"], ["users.id"], name=op.f("fk_submissions_user_id_users"), ondelete="CASCADE"
        ),
        sa.PrimaryKeyConstraint("id", name=op.f("pk_submissions")),
    )
    with op.batch_alter_table("submissions", schema=None) as batch_op:
        batch_op.create_index(batch_op.f("ix_submissions_method_id"), ["method_id"], unique=False)
        batch_op.create_index("ix_submissions_status_queued_at", ["status", "queued_at"], unique=False)
        batch_op.create_index(batch_op.f("ix_submissions_track_id"), ["track_id"], unique=False)
        batch_op.create_index(
            "ix_submissions_user_id_track_id_created_at", ["user_id", "track_id", "created_at"], unique=False
        )

    op.create_table(
        "track_sessions",
        sa.Column("id", sa.Integer(), nullable=False),
        sa.Column("track_id", sa.Integer(), nullable=False),
        sa.Column("session_id", sa.Integer(), nullable=False),
        sa.Column("mapping_session_id", sa.Integer(), nullable=True),
        sa.Column("position", sa.Integer(), nullable=False),
        sa.ForeignKeyConstraint(
            ["mapping_session_id"],
            ["benchmark_sessions.id"],
            name=op.f("fk_track_sessions_mapping_session_id_benchmark_sessions"),
        ),
        sa.ForeignKeyConstraint(
            ["session_id"],
            ["benchmark_sessions.id"],
            name=op.f("fk_track_sessions_session_id_benchmark_sessions"),
            ondelete="CASCADE",
        ),
        sa.ForeignKeyConstraint(
            ["track_id"], ["tracks.id"], name=op.f("fk_track_sessions_track_id_tracks"), ondelete="CASCADE"
        ),
        sa.PrimaryKeyConstraint("id", name=op.f("pk_track_sessions")),
        sa.UniqueConstraint("track_id", "session_id", name=op.f("uq_track_sessions_track_id_session_id")),
    )
    with op.batch_alter_table("track_sessions", schema=None) as batch_op:
        batch_op.create_index(batch_op.f("ix_track_sessions_track_id"), ["track_id"], unique=False)

    op.create_table(
        "aggregate_results",
        sa.Column("id", sa.Integer(), nullable=False),
        sa.Column("submission_id", sa.Integer(), nullable=False),
        sa.Column("gt_version_id", sa.Integer(), nullable=False),
        sa.Column("scorer_version", sa.String(length=32), nullable=False),
        sa.Column("complete", sa.Boolean(), nullable=False),
        sa.Column("n_sessions", sa.Integer(), nullable=False),
        sa.Column("n_failed", sa.Integer(), nullable=False),
        sa.Column("rank_value", sa.Float(), nullable=True),
        sa.Column("metrics", sa.JSON(), nullable=False),
        sa.Column("created_at", sa.DateTime(timezone=True), nullable=False),
        sa.ForeignKeyConstraint(
            ["gt_version_id"],
            ["ground_truth_versions.id"],
            name=op.f("fk_aggregate_results_gt_version_id_ground_truth_versions"),
            ondelete="CASCADE",
        ),
        sa.ForeignKeyConstraint(
            ["submission_id"],
            ["submissions.id"],
            name=op.f("fk_aggregate_results_submission_id_submissions"),
            ondelete="CASCADE",
        ),
        sa.PrimaryKeyConstraint("id", name=op.f("pk_aggregate_results")),
        sa.UniqueConstraint(
            "submission_id",
            "gt_version_id",
            "scorer_version",
            name=op.f("uq_aggregate_results_submission_id_gt_version_id_scorer_version"),
        ),
    )
    with op.batch_alter_table("aggregate_results", schema=None) as batch_op:
        batch_op.create_index(
            batch_op.f("ix_aggregate_results_gt_version_id"), ["gt_version_id"], unique=False
        )
        batch_op.create_index(
            batch_op.f("ix_aggregate_results_submission_id"), ["submission_id"], unique=False
        )

    op.create_table(
        "rule_events",
        sa.Column("id", sa.Integer(), nullable=False),
        sa.Column("user_id", sa.Integer(), nullable=True),
        sa.Column("track_id", sa.Integer(), nullable=True),
        sa.Column("submission_id", sa.Integer(), nullable=True),
        sa.Column("kind", sa.String(length=32), nullable=False),
        sa.Column("detail", sa.Text(), nullable=False),
        sa.Column("created_at", sa.DateTime(timezone=True), nullable=False),
        sa.ForeignKeyConstraint(
            ["submission_id"],
            ["submissions.id"],
            name=op.f("fk_rule_events_submission_id_submissions"),
            ondelete="CASCADE",
        ),
        sa.ForeignKeyConstraint(
            ["track_id"], ["tracks.id"], name=op.f("fk_rule_events_track_id_tracks"), ondelete="CASCADE"
        ),
        sa.ForeignKeyConstraint(
            ["user_id"], ["users.id"], name=op.f("fk_rule_events_user_id_users"), ondelete="CASCADE"
        ),
        sa.PrimaryKeyConstraint("id", name=op.f("pk_rule_events")),
    )
    with op.batch_alter_table("rule_events", schema=None) as batch_op:
        batch_op.create_index(
            "ix_rule_events_user_id_track_id_created_at", ["user_id", "track_id", "created_at"], unique=False
        )

    op.create_table(
        "session_results",
        sa.Column("id", sa.Integer(), nullable=False),
        sa.Column("submission_id", sa.Integer(), nullable=False),
        sa.Column("session_id", sa.Integer(), nullable=False),
        sa.Column("gt_version_id", sa.Integer(), nullable=False),
        sa.Column("scorer_version", sa.String(length=32), nullable=False),
        sa.Column("ok", sa.Boolean(), nullable=False),
        sa.Column("error", sa.Text(), nullable=True),
        sa.Column("metrics", sa.JSON(), nullable=False),
        sa.Column("series_file_id", sa.Integer(), nullable=True),
        sa.Column("plot_file_id", sa.Integer(), nullable=True),
        sa.Column("created_at", sa.DateTime(timezone=True), nullable=False),
        sa.ForeignKeyConstraint(
            ["gt_version_id"],
            ["ground_truth_versions.id"],
            name=op.f("fk_session_results_gt_version_id_ground_truth_versions"),
            ondelete="CASCADE",
        ),
        sa.ForeignKeyConstraint(
            ["plot_file_id"], ["stored_files.id"], name=op.f("fk_session_results_plot_file_id_stored_files")
        ),
        sa.ForeignKeyConstraint(
            ["series_file_id"],
            ["stored_files.id"],
            name=op.f("fk_session_results_series_file_id_stored_files"),
        ),
        sa.ForeignKeyConstraint(
            ["session_id"],
            ["benchmark_sessions.id"],
            name=op.f("fk_session_results_session_id_benchmark_sessions"),
            ondelete="CASCADE",
        ),
        sa.ForeignKeyConstraint(
            ["submission_id"],
            ["submissions.id"],
            name=op.f("fk_session_results_submission_id_submissions"),
            ondelete="CASCADE",
        ),
        sa.PrimaryKeyConstraint("id", name=op.f("pk_session_results")),
        sa.UniqueConstraint(
            "submission_id",
            "session_id",
            "gt_version_id",
            "scorer_version",
            name=op.f("uq_session_results_submission_id_session_id_gt_version_id_scorer_version"),
        ),
    )
    with op.batch_alter_table("session_results", schema=None) as batch_op:
        batch_op.create_index(batch_op.f("ix_session_results_submission_id"), ["submission_id"], unique=False)


def downgrade() -> None:
    with op.batch_alter_table("session_results", schema=None) as batch_op:
        batch_op.drop_index(batch_op.f("ix_session_results_submission_id"))

    op.drop_table("session_results")
    with op.batch_alter_table("rule_events", schema=None) as batch_op:
        batch_op.drop_index("ix_rule_events_user_id_track_id_created_at")

    op.drop_table("rule_events")
    with op.batch_alter_table("aggregate_results", schema=None) as batch_op:
        batch_op.drop_index(batch_op.f("ix_aggregate_results_submission_id"))
        batch_op.drop_index(batch_op.f("ix_aggregate_results_gt_version_id"))

    op.drop_table("aggregate_results")
    with op.batch_alter_table("track_sessions", schema=None) as batch_op:
        batch_op.drop_index(batch_op.f("ix_track_sessions_track_id"))

    op.drop_table("track_sessions")
    with op.batch_alter_table("submissions", schema=None) as batch_op:
        batch_op.drop_index("ix_submissions_user_id_track_id_created_at")
        batch_op.drop_index(batch_op.f("ix_submissions_track_id"))
        batch_op.drop_index("ix_submissions_status_queued_at")
        batch_op.drop_index(batch_op.f("ix_submissions_method_id"))

    op.drop_table("submissions")
    op.drop_table("quota_counters")
    with op.batch_alter_table("ground_truth_arrays", schema=None) as batch_op:
        batch_op.drop_index(batch_op.f("ix_ground_truth_arrays_session_id"))

    op.drop_table("ground_truth_arrays")
    with op.batch_alter_table("tracks", schema=None) as batch_op:
        batch_op.drop_index(batch_op.f("ix_tracks_benchmark_id"))

    op.drop_table("tracks")
    with op.batch_alter_table("methods", schema=None) as batch_op:
        batch_op.drop_index(batch_op.f("ix_methods_user_id"))

    op.drop_table("methods")
    with op.batch_alter_table("ground_truth_versions", schema=None) as batch_op:
        batch_op.drop_index(batch_op.f("ix_ground_truth_versions_benchmark_id"))

    op.drop_table("ground_truth_versions")
    with op.batch_alter_table("benchmark_sessions", schema=None) as batch_op:
        batch_op.drop_index(batch_op.f("ix_benchmark_sessions_benchmark_id"))

    op.drop_table("benchmark_sessions")
    with op.batch_alter_table("api_tokens", schema=None) as batch_op:
        batch_op.drop_index(batch_op.f("ix_api_tokens_user_id"))

    op.drop_table("api_tokens")
    op.drop_table("users")
    with op.batch_alter_table("stored_files", schema=None) as batch_op:
        batch_op.drop_index("ix_stored_files_kind_sha256")

    op.drop_table("stored_files")
    op.drop_table("benchmarks")
