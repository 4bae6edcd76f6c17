"""Results as plain JSON values: the one conversion shared by the CLI's `--json` output and the
results the worker stores (DESIGN.md §9).

- NaN and ±inf become null: they arise only for undefined quantities (no pairs, no drift segment),
  and JSON has no literal for them.
- numpy scalars become Python scalars (`np.int64` → int, `np.float32` → float, `np.bool_` → bool)
  and arrays become nested lists, so `json.dumps(..., allow_nan=False)` never meets a type it
  cannot write.
- tuples become lists; mapping keys become strings spelled as `json.dumps` spells them (`1` →
  "1", `True` → "true", `None` → "null"), so a stored dict equals the same dict read back.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np


def json_safe(value: Any) -> Any:
    """`value` with every nested dict, list, tuple, numpy array and scalar converted (module doc)."""
    if isinstance(value, dict):
        return {_json_key(k): json_safe(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [json_safe(v) for v in value]
    if isinstance(value, np.ndarray):
        return json_safe(value.tolist())
    if isinstance(value, np.generic):
        return json_safe(value.item())
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def _json_key(key: Any) -> str:
    """A mapping key as `json.dumps` writes it; other keys (never JSON) by their `str`."""
    if isinstance(key, np.generic):
        key = key.item()
    if isinstance(key, str):
        return key
    if key is True:
        return "true"
    if key is False:
        return "false"
    if key is None:
        return "null"
    if isinstance(key, int):
        return int.__repr__(key)
    if isinstance(key, float) and math.isfinite(key):
        return float.__repr__(key)
    return str(key)
