"""Numbers printed at the precision they have.

A number computed by a fit, an optimiser or floating-point arithmetic carries an uncertainty: its
standard error, the optimiser's tolerance, or the rounding of the machine that computed it.  Printed
with more digits than that, its last digits are noise, and they differ from one CPU to the next
(OpenBLAS picks its kernels by processor, numba compiles for the host).  These helpers print a
number with the digits it has, so that the book's outputs are the same on any machine:

* :func:`pm` -- a value and its standard error, ``"46 100 ± 1 200"``: the standard error rounded by
  the Particle Data Group's rule (two significant digits if its leading three digits are 100-354,
  one if 355-949, and 950-999 rounded up to 1000 with two), the value to the same decimal place.
* :func:`sd` -- a standard error or deviation alone, rounded by the same rule.
* :func:`sig` -- a value to a number of significant digits (for a value known to a relative tolerance).
* :func:`tiny` -- a value that should be zero and is at machine precision: ``"below 1e-10"``.
* :func:`decimals_for` -- the decimal place the PDG rule gives, for rounding a table column.
* :func:`pm1`, :func:`decimals_one` -- a value and its standard error to *one* significant digit:
  for the end point of an optimiser, whose last digits move with the machine's rounding (the
  diagnosis's fits on two CPUs agree to about 1/200 of a standard error, and a finer grid than
  the standard error's leading digit would let one number in a few dozen flip).

Rounding cannot make every output independent of the last bits (a value exactly on a rounding
boundary flips however coarse the grid), but it makes a flip as unlikely as the ratio of the
variation to the grid; the book's cross-CPU check (``make test-cross-cpu``) measures what is left.
"""
from __future__ import annotations

import math

import numpy as np

__all__ = ["decimals_for", "decimals_one", "round_se", "guarded", "pm", "pm1", "sd", "sig", "tiny", "thousands", "whole"]


def decimals_for(se: float) -> int:
    """Decimal place (as for :func:`round`) to which a value with standard error ``se`` is quoted.

    The PDG rule: look at the three leading digits of ``se``; 100-354: two significant digits;
    355-949: one; 950-999: round ``se`` up to 1000 and keep two.  A non-positive or non-finite ``se``
    gives 6 decimals (nothing to go by; callers should not print such a value as a result).
    """
    se = abs(float(se))
    if not math.isfinite(se) or se == 0.0:
        return 6
    exponent = math.floor(math.log10(se))
    # three leading digits, 100..999 (the quotient's last bit can fall short: 0.0355 / 1e-4 is
    # 354.99999999999994, so it is nudged up by far less than one in the third digit)
    lead = int(se / 10.0 ** (exponent - 2) * (1.0 + 1e-12))
    if lead < 100:                                   # guard against log10 rounding
        exponent -= 1
        lead = int(se / 10.0 ** (exponent - 2) * (1.0 + 1e-12))
    if lead <= 354:
        digits = 2
    elif lead <= 949:
        digits = 1
    else:
        digits = 2
        exponent += 1                                # 950-999 -> 1000 with two digits: "1.0"
    return -(exponent - digits + 1)


def decimals_one(se: float) -> int:
    """Decimal place (as for :func:`round`) of ``se``'s leading digit, after rounding it to that
    digit (0.0096 -> 0.01: 2); 6 for a non-positive or non-finite ``se``."""
    se = abs(float(se))
    if not math.isfinite(se) or se == 0.0:
        return 6
    d = -math.floor(math.log10(se))
    if round(se, d) >= 10.0 ** (1 - d):              # 0.0096 rounds up to the next decade
        d -= 1
    return d


def pm1(value: float, se: float, unit: str = "") -> str:
    """``"value ± se unit"`` with the standard error to one significant digit and the value to the
    same decimal place (:func:`decimals_one`): ``pm1(0.006323, 0.00528, "rad") == "0.006 ± 0.005 rad"``."""
    d = decimals_one(se)
    text = f"{thousands(round(float(value), d), d)} ± {thousands(round(abs(float(se)), d), d)}"
    return f"{text} {unit}".rstrip()


def whole(x: float) -> str:
    """``x`` signed, to the whole unit, and a value that rounds to zero as ``"0"`` (not ``"-0"`` or
    ``"+0"``, whose sign would follow the last bits): a shift in standard errors, as the
    diagnosis's report and chapter 7 print it."""
    return f"{x:+.0f}" if round(x) else "0"


def round_se(value: float, se: float) -> tuple[float, float, int]:
    """``(value, se, decimals)`` rounded by :func:`decimals_for`."""
    d = decimals_for(se)
    se_r = round(abs(float(se)), d)
    if se_r == 0.0:                                  # 950-999 case rounds up, never to zero
        se_r = 10.0 ** (-d)
    return round(float(value), d), se_r, d


def guarded(value: float, se: float, guard: int = 2) -> float:
    """``value`` rounded ``guard`` decimal places finer than :func:`decimals_for` (``se``): how a
    result file stores a fitted value that other computations use.  The guard digits keep the
    rounding far below the uncertainty (correlated parameters stay consistent), while the digits
    that only carry the CPU's rounding are dropped."""
    return round(float(value), decimals_for(se) + guard)


def thousands(x: float, decimals: int = 0) -> str:
    """``x`` with ``decimals`` decimals (none if negative) and a thin space between thousands."""
    text = f"{x:,.{max(decimals, 0)}f}"
    return text.replace(",", "\u2009")


def pm(value: float, se: float, unit: str = "", group: bool = True) -> str:
    """``"value ± se unit"`` at the precision the standard error supports (:func:`round_se`)."""
    v, s, d = round_se(value, se)
    fmt = (lambda x: thousands(x, d)) if group else (lambda x: f"{x:.{max(d, 0)}f}")
    text = f"{fmt(v)} ± {fmt(s)}"
    return f"{text} {unit}".rstrip()


def sd(se: float, unit: str = "") -> str:
    """A standard error or deviation quoted alone, rounded by the PDG rule of :func:`decimals_for`."""
    _, s, d = round_se(0.0, se)
    return f"{thousands(s, d)} {unit}".rstrip()


def sig(x: float, digits: int = 3) -> str:
    """``x`` to ``digits`` significant digits (``g`` format), for a value known to about
    ``10**-digits`` relative.  Zero and non-finite values are printed as they are."""
    x = float(x)
    if x == 0.0 or not math.isfinite(x):
        return f"{x:g}"
    return f"{x:.{digits}g}"


def tiny(x: float, floor: float = 1e-10, unit: str = "") -> str:
    """A value that is zero up to rounding: ``"below 1e-10"`` (with ``unit``) if ``|x| < floor``,
    else the value to one significant digit (then it is not at machine precision)."""
    x = float(np.max(np.abs(x)))
    text = f"below {_e(floor)}" if x < floor else _e(x)
    return f"{text} {unit}".rstrip()


def _e(x: float) -> str:
    """``1e-10`` rather than Python's ``1e-10``/``1e-09`` mix: one digit, exponent without padding."""
    mantissa, exponent = f"{x:.0e}".split("e")
    return f"{mantissa}e{int(exponent)}"
