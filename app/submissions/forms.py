"""The upload form, parsed once: the multipart fields of `POST /api/v1/submissions` and of the web
form `POST /submit` become one `SubmissionCreate` here, so both answer a bad field with the same
validation and the same message (`<field>: <what is wrong>`, 422)."""

from __future__ import annotations

from typing import Annotated

from fastapi import Depends, Form

from app.submissions.schemas import SubmissionCreate


def submission_create(
    track: str,
    method_name: str,
    *,
    format: str = "tum",
    description: str = "",
    setting: str = "",
    runtime_s: str | float | None = None,
    hardware: str = "",
    paper_url: str = "",
    code_url: str = "",
    monocular: bool | None = None,
    anonymous: bool = False,
) -> SubmissionCreate:
    """The form's fields as a validated `SubmissionCreate` (pydantic's `ValidationError` names the
    field). Names and URLs lose surrounding blanks; an empty runtime (an empty number field of a
    browser form) means "not given"; any other text must be a non-negative finite number."""
    if isinstance(runtime_s, str):
        runtime_s = runtime_s.strip() or None
    return SubmissionCreate.model_validate(
        {
            "track": track.strip(),
            "method_name": method_name.strip(),
            "format": format.strip() or "tum",
            "description": description,
            "setting": setting.strip(),
            "runtime_s": runtime_s,
            "hardware": hardware.strip(),
            "paper_url": paper_url.strip(),
            "code_url": code_url.strip(),
            "monocular": monocular,
            "anonymous": anonymous,
        }
    )


def upload_form(
    track: Annotated[str, Form()],
    method_name: Annotated[str, Form()],
    format: Annotated[str, Form()] = "tum",
    description: Annotated[str, Form()] = "",
    setting: Annotated[str, Form(description="sensors used: mono, stereo, +IMU, ...")] = "",
    runtime_s: Annotated[str, Form(description="seconds per frame; empty: not given")] = "",
    hardware: Annotated[str, Form()] = "",
    paper_url: Annotated[str, Form()] = "",
    code_url: Annotated[str, Form()] = "",
    monocular: Annotated[bool | None, Form(description="scale-free method (Sim(3) on mapping)")] = None,
    anonymous: Annotated[bool, Form()] = False,
) -> SubmissionCreate:
    """The FastAPI dependency both upload routes declare (the file is a parameter of its own)."""
    return submission_create(
        track,
        method_name,
        format=format,
        description=description,
        setting=setting,
        runtime_s=runtime_s,
        hardware=hardware,
        paper_url=paper_url,
        code_url=code_url,
        monocular=monocular,
        anonymous=anonymous,
    )


UploadForm = Annotated[SubmissionCreate, Depends(upload_form)]
