"""What a response may say about a session whose ground truth is hidden (split `test`).

A fitted alignment maps the submitted estimate into the ground-truth frame: its rotation and
translation, combined with the submitted trajectory, give the hidden ground truth's pose at every
matched time up to the residual error (and T_WG, the map-to-world transform of place recognition,
does the same for localizations). So for hidden sessions those are removed from every response;
the per-session numbers, the alignment method, scale and tilt stay.
"""

from __future__ import annotations

from collections.abc import Collection, Mapping
from typing import Any

TRANSFORM_KEYS = frozenset({"rotation", "translation", "T_WG"})
"""Keys that carry a transform into the ground-truth frame, wherever they sit in a result."""


def _without_transforms(value: Any) -> Any:
    if isinstance(value, Mapping):
        return {k: _without_transforms(v) for k, v in value.items() if k not in TRANSFORM_KEYS}
    if isinstance(value, list):
        return [_without_transforms(v) for v in value]
    return value


def redact_hidden_transform(
    sessions: Mapping[str, Mapping[str, Any]], hidden_sessions: Collection[str]
) -> dict[str, dict[str, Any]]:
    """Per-session results (session name → result dict) with every transform into the ground-truth
    frame removed from the sessions in `hidden_sessions`; other sessions are copied unchanged.
    Pure: the input is not modified."""
    return {
        name: _without_transforms(result) if name in hidden_sessions else dict(result)
        for name, result in sessions.items()
    }
