"""argparse value types shared by the command modules: a bad value is argparse's one-line error."""

from __future__ import annotations

import argparse
import math


def finite_float(text: str) -> float:
    """A finite decimal number (no NaN, no infinity)."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"expected a finite number, got {text!r}")
    return value
