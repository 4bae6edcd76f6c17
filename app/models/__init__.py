"""The ORM: one import point (Alembic's env.py and the app import `Base` and every model from here)."""

from app.models.accounts import ApiToken, LoginThrottle, User
from app.models.base import Base, UTCDateTime, utcnow
from app.models.benchmarks import (
    Benchmark,
    BenchmarkSession,
    GroundTruthArray,
    GroundTruthVersion,
    Track,
    TrackSession,
)
from app.models.files import StoredFile
from app.models.leaderboard import LeaderboardBasis, LeaderboardEntry, LeaderboardSessionEntry
from app.models.submissions import (
    ACTIVE_STATUSES,
    QUOTA_STATUSES,
    RANKED_STATUSES,
    RESCORE_STATUSES,
    TERMINAL_STATUSES,
    AggregateResult,
    Method,
    QuotaCounter,
    ResultFigure,
    RuleEvent,
    RuleEventKind,
    SessionResult,
    Submission,
    SubmissionStatus,
)
from app.models.workers import WorkerHeartbeat

__all__ = [
    "ACTIVE_STATUSES",
    "QUOTA_STATUSES",
    "RANKED_STATUSES",
    "RESCORE_STATUSES",
    "TERMINAL_STATUSES",
    "AggregateResult",
    "ApiToken",
    "Base",
    "Benchmark",
    "BenchmarkSession",
    "GroundTruthArray",
    "GroundTruthVersion",
    "LeaderboardBasis",
    "LeaderboardEntry",
    "LeaderboardSessionEntry",
    "LoginThrottle",
    "Method",
    "QuotaCounter",
    "ResultFigure",
    "RuleEvent",
    "RuleEventKind",
    "SessionResult",
    "StoredFile",
    "Submission",
    "SubmissionStatus",
    "Track",
    "TrackSession",
    "UTCDateTime",
    "User",
    "WorkerHeartbeat",
    "utcnow",
]
