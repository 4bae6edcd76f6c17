"""Exact decimal text -> integer conversion of timestamps (never through a float)."""

from __future__ import annotations

import math
import re
from decimal import ROUND_HALF_EVEN, Decimal, InvalidOperation

import numpy as np

from app.scoring.formats.layout import _Problem
from app.scoring.types import IntArray

_PLAIN_DECIMAL = re.compile(r"[+-]?(\d+\.?\d*|\.\d+)\Z")


def _decimal_token_to_int(token: str, digits: int) -> int:
    """One decimal token -> int(value * 10^digits), exact.

    Rounds half to even beyond nanosecond resolution. Raises ValueError for non-numbers.
    """
    try:
        value = Decimal(token)
    except InvalidOperation:
        raise ValueError(token) from None
    if not value.is_finite():
        raise ValueError(token)
    return int((value.scaleb(digits)).to_integral_value(rounding=ROUND_HALF_EVEN))


def _decimal_tokens_to_int(tokens: list[str], digits: int, unit: str = "seconds") -> IntArray:
    """Decimal strings -> int64 of value * 10^digits, exactly; vectorised for plain decimals.

    Raises `_Problem(row=i)` naming the first token that is not a number or overflows int64.
    """
    n = len(tokens)
    if n == 0:
        return np.zeros(0, dtype=np.int64)
    try:
        arr = np.array(tokens, dtype="S")
    except UnicodeEncodeError:
        return _decimal_tokens_to_int_slow(tokens, digits, unit)
    if arr.dtype.itemsize > 40:
        return _decimal_tokens_to_int_slow(tokens, digits, unit)
    negative = np.strings.startswith(arr, b"-")
    body = np.strings.lstrip(arr, b"+-")
    int_part, _, frac_part = np.strings.partition(body, b".")
    frac_len = np.strings.str_len(frac_part)
    odd = (
        (frac_len > digits)
        | (np.strings.str_len(int_part) > 18)
        | ((np.strings.str_len(arr) - np.strings.str_len(body)) > 1)
    )
    if odd.any():
        return _decimal_tokens_to_int_slow(tokens, digits, unit)
    int_part = np.where(np.strings.str_len(int_part) == 0, b"0", int_part)
    if digits > 0:
        frac_part = np.strings.ljust(frac_part, digits, b"0")
    if not (np.strings.isdigit(int_part).all() and (digits == 0 or np.strings.isdigit(frac_part).all())):
        return _decimal_tokens_to_int_slow(tokens, digits, unit)
    if np.any((np.strings.str_len(body) == 0) | (body == b".")):
        return _decimal_tokens_to_int_slow(tokens, digits, unit)
    whole = int_part.astype(np.int64)
    scale = 10**digits
    if np.any(whole > (np.iinfo(np.int64).max // scale) - 1):
        return _decimal_tokens_to_int_slow(tokens, digits, unit)
    out = whole * scale
    if digits > 0:
        out += frac_part.astype(np.int64)
    return np.where(negative, -out, out)


def _decimal_tokens_to_int_slow(tokens: list[str], digits: int, unit: str) -> IntArray:
    limit = np.iinfo(np.int64).max
    out = np.empty(len(tokens), dtype=np.int64)
    for i, token in enumerate(tokens):
        if not _PLAIN_DECIMAL.match(token) and not _is_finite_number(token):
            raise _Problem(f"timestamp {token!r} is not a finite decimal number", row=i)
        if digits == 0 and ("e" in token or "E" in token):
            # e.g. 1.537165e+18: an integer value, but its digits were rounded away when written
            raise _Problem(
                f"timestamp {token!r} is in exponent notation: integer {unit} must be written out in full",
                row=i,
            )
        if digits == 0 and "." in token.lstrip("+-").rstrip("0").rstrip("."):
            raise _Problem(f"timestamp {token!r} has a fraction: it looks like seconds, not {unit}", row=i)
        value = _decimal_token_to_int(token, digits)
        if abs(value) > limit:
            raise _Problem(
                f"timestamp {token!r} is too large for {unit}: is it in nanoseconds or microseconds?",
                row=i,
            )
        out[i] = value
    return out


def _is_float(token: str) -> bool:
    try:
        float(token)
    except ValueError:
        return False
    return True


def _is_finite_number(token: str) -> bool:
    try:
        return math.isfinite(float(token))
    except ValueError:
        return False
