"""A figure a command prints against its file's value: the printed text is the value
rounded to the digits shown."""

from __future__ import annotations

import math


def half_unit(printed: str) -> float:
    """Half a unit in the last printed digit (``1.07``: 0.005, ``228``: 0.5, ``1.5e-05``:
    5e-07)."""
    mantissa, _, exponent = printed.lower().partition("e")
    decimals = len(mantissa.partition(".")[2])
    return 0.5 * 10.0 ** (int(exponent or 0) - decimals)


def close(printed: str, value: float) -> bool:
    """printed is value rounded to the digits shown: within half a unit of its last digit.
    Python rounds the binary value exactly, so the only other error is reading the text
    back and the subtraction, half an ulp each: two ulps of slack."""
    half = half_unit(printed)
    return abs(float(printed) - value) <= half + 2 * math.ulp(abs(value) + half)
