"""The pure redaction of fitted transforms from hidden sessions' results."""

from __future__ import annotations

import copy

from app.submissions.redaction import redact_hidden_transform

RESULT = {
    "ok": True,
    "alignment": {
        "method": "se3",
        "scale": 1.0,
        "rotation": [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
        "translation": [1.0, 2.0, 3.0],
        "z_tilt_median_deg": 0.5,
    },
    "ate": {"trans": {"rmse": 0.1}},
    "recall": {"percent": [10.0], "T_WG": [[1.0]]},
}


def test_hidden_sessions_lose_rotation_translation_and_t_wg_and_keep_every_number() -> None:
    sessions = {"A/test": copy.deepcopy(RESULT), "B/train": copy.deepcopy(RESULT)}
    redacted = redact_hidden_transform(sessions, {"A/test"})
    assert redacted["A/test"] == {
        "ok": True,
        "alignment": {"method": "se3", "scale": 1.0, "z_tilt_median_deg": 0.5},
        "ate": {"trans": {"rmse": 0.1}},
        "recall": {"percent": [10.0]},
    }
    assert redacted["B/train"] == RESULT  # a public session keeps its transform
    assert sessions == {"A/test": RESULT, "B/train": RESULT}  # the input is untouched


def test_nothing_hidden_changes_nothing() -> None:
    assert redact_hidden_transform({"A": RESULT}, set()) == {"A": RESULT}
    assert redact_hidden_transform({}, {"A"}) == {}
