"""Storing the figures the worker draws after scoring (DESIGN §7), beside the results they show.

The worker writes the scores first (`scoring.write_scores`, committed), then draws each session's
figures from the inputs the ground-truth policy allowed (`app.plots.inputs`, no database, no
transaction) and stores them here in a second short transaction: a figure never delays a score,
and one that fails to draw or store leaves the scores as they are. Each figure belongs to its
session-result row, so it carries that row's ground-truth and scorer versions.
"""

from __future__ import annotations

import hashlib
import logging
from collections.abc import Mapping, Sequence

from sqlalchemy.orm import Session

from app.core import storage
from app.models import ResultFigure, utcnow
from app.plots.figures import RenderedFigure
from app.submissions.repository import SubmissionRepository

log = logging.getLogger(__name__)

FIGURE_KIND = "plot"
"""`StoredFile.kind` of a figure."""


def store_figures(
    db: Session,
    submission_id: int,
    gt_version_id: int,
    scorer_version: str,
    drawn: Mapping[int, Sequence[RenderedFigure]],
) -> int:
    """Attach the drawn figures (session id -> figures) to the submission's result rows of these
    versions; the number stored. A session without a row (a re-score removed it meanwhile) or a
    figure its row already has (a concurrent run of the same versions drew the same) is skipped."""
    repo = SubmissionRepository(db)
    rows = {r.session_id: r for r in repo.session_results(submission_id, gt_version_id, scorer_version)}
    present = {(f.session_result_id, f.name) for f in repo.figures_of_results([r.id for r in rows.values()])}
    stored = 0
    for session_id, figures in drawn.items():
        row = rows.get(session_id)
        if row is None:
            log.info(
                "submission %s: session %s has no result row any more; figures dropped",
                submission_id,
                session_id,
            )
            continue
        for figure in figures:
            if (row.id, str(figure.name)) in present:
                continue
            file = storage.store_bytes(
                db,
                figure.png,
                kind=FIGURE_KIND,
                filename=f"{submission_id}-{row.id}-{figure.name}.png",
                media_type="image/png",
            )
            db.add(
                ResultFigure(
                    session_result_id=row.id,
                    name=str(figure.name),
                    file_id=file.id,
                    width_px=figure.width_px,
                    height_px=figure.height_px,
                    size_bytes=len(figure.png),
                    sha256=hashlib.sha256(figure.png).hexdigest(),
                    created_at=utcnow(),
                )
            )
            stored += 1
    db.flush()
    return stored
