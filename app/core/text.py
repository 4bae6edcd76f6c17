"""Text field types for request schemas: what a person can type, never what breaks storage or a log.

`Text` refuses NUL (PostgreSQL cannot store it, SQLite silently would, so the two backends would
disagree); `Name` also refuses every other control character (C0, DEL and C1: they reorder or
hide text in terminals, logs and CSV exports). Pydantic reports the field:
`method_name: Value error, control character U+0007 is not allowed`.
"""

from __future__ import annotations

import re
from typing import Annotated

from pydantic import AfterValidator

_CONTROL = re.compile(r"[\x00-\x1f\x7f-\x9f]")


def refuse_nul(value: str) -> str:
    if "\x00" in value:
        raise ValueError("NUL characters are not allowed")
    return value


def refuse_control(value: str) -> str:
    refuse_nul(value)
    found = _CONTROL.search(value)
    if found is not None:
        raise ValueError(f"control character U+{ord(found.group()):04X} is not allowed")
    return value


Text = Annotated[str, AfterValidator(refuse_nul)]
"""Free text (descriptions, passwords): anything but NUL."""

Name = Annotated[str, AfterValidator(refuse_control)]
"""A name, label or URL: no control characters at all."""
