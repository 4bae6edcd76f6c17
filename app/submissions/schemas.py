"""API schemas of submissions and their results."""

from __future__ import annotations

from datetime import datetime
from typing import Annotated, Any

from pydantic import AfterValidator, BaseModel, Field

from app.core.text import Name, Text
from app.submissions.bibtex import check_bibtex

BibTeX = Annotated[str, AfterValidator(check_bibtex)]
"""One strict BibTeX entry or empty (`app.submissions.bibtex.check_bibtex` says what is wrong)."""


class SubmissionCreate(BaseModel):
    """The form fields of `POST /api/v1/submissions` (the file comes separately)."""

    track: Name = Field(min_length=1, max_length=100)
    method_name: Name = Field(min_length=1, max_length=100)
    format: Name = "tum"
    description: Text = Field(default="", max_length=10_000)
    setting: Name = Field(default="", max_length=100, description="sensors used: mono, stereo, +IMU, ...")
    runtime_s: float | None = Field(default=None, ge=0, allow_inf_nan=False)
    hardware: Name = Field(default="", max_length=200)
    paper_url: Name = Field(default="", max_length=500)
    code_url: Name = Field(default="", max_length=500)
    monocular: bool | None = Field(
        default=None, description="scale-free method: Sim(3) on mapping tracks (None: keep the method's)"
    )
    anonymous: bool = False


class MethodUpdate(BaseModel):
    """A method owner's edit of its metadata; limits as for `SubmissionCreate` (and the columns)."""

    setting: Name | None = Field(default=None, max_length=100)
    monocular: bool | None = None
    description: Text | None = Field(default=None, max_length=10_000)
    runtime_s: float | None = Field(default=None, ge=0, allow_inf_nan=False)
    hardware: Name | None = Field(default=None, max_length=200)
    paper_url: Name | None = Field(default=None, max_length=500)
    code_url: Name | None = Field(default=None, max_length=500)
    bibtex: BibTeX | None = Field(
        default=None,
        description="one BibTeX entry citing the method; empty: a generated @misc entry is shown",
    )


class QuotaRead(BaseModel):
    remaining_day: int | None
    remaining_month: int | None
    remaining_rejected_day: int | None
    next_allowed_at: datetime | None
    day_resets_at: datetime | None
    month_resets_at: datetime | None


class SubmissionAccepted(BaseModel):
    id: int
    status: str
    url: str
    quota: QuotaRead


class ResultsRead(BaseModel):
    gt_version: int
    scorer_version: str
    complete: bool
    aggregate: dict[str, Any]
    sessions: dict[str, dict[str, Any]]


class FigureRead(BaseModel):
    """A stored figure of one session result (drawn by the worker after scoring)."""

    id: int
    session: str
    name: str = Field(description="trajectory | error | drift | localizations | histogram")
    alt: str
    width_px: int
    height_px: int
    url: str = Field(description="the PNG; same visibility as the submission")
    gt_version: int | None
    scorer_version: str


class SubmissionRead(BaseModel):
    id: int
    status: str
    error: str | None
    track: str
    method_name: str
    format: str
    owner: str | None = Field(description="null for anonymous entries shown to others")
    anonymous: bool
    published: bool
    is_baseline: bool
    attempts: int
    created_at: datetime
    queued_at: datetime | None
    started_at: datetime | None
    finished_at: datetime | None
    results: ResultsRead | None
    history: list[dict[str, Any]] = Field(default_factory=list, description="earlier result versions")
    figures: list[FigureRead] = Field(
        default_factory=list,
        description="figures of the shown results; a session whose ground truth is hidden has no "
        "trajectory or localization map",
    )


class SubmissionSummary(BaseModel):
    id: int
    status: str
    track: str
    method_name: str
    published: bool
    created_at: datetime
    finished_at: datetime | None
    rank_value: float | None
    complete: bool | None


class MethodRead(BaseModel):
    id: int
    name: str
    setting: str
    monocular: bool
    description: str
    runtime_s: float | None
    hardware: str
    paper_url: str
    code_url: str
    bibtex: str = Field(description="the owner's BibTeX entry; empty when none was given")


class ModerationUpdate(BaseModel):
    hidden: bool | None = None
    flagged: bool | None = None
    verified: bool | None = None
    is_baseline: bool | None = None


class RescoreRequest(BaseModel):
    track: Name | None = Field(default=None, max_length=100)
    force: bool = False


class RescoreQueued(BaseModel):
    queued: list[int]


class QueueStatusRead(BaseModel):
    submissions: dict[str, int]
    finished_last_hour: int
    finished_last_day: int
    median_upload_to_score_s_last_day: float | None = Field(
        description="median seconds from upload to score of the submissions first scored in the last 24 h"
    )
    scored_last_day: int = Field(description="how many submissions that median is over")
    median_upload_to_score_s_last_100: float | None = Field(
        description="the same median over the 100 most recently first-scored submissions"
    )
    scored_last_100: int = Field(description="how many submissions that median is over (at most 100)")
