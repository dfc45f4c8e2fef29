"""How the report prints a number: env steps in k or M, counts of draws, shares and p values.

One rule each, so that the tables, the comparisons' measures and the sentences under them print
the same number the same way.
"""

from __future__ import annotations


def steps(n: float | None) -> str:
    """Env steps in k (below 10⁵) or M; "never" for None, a level no run reached."""
    if n is None:
        return "never"
    return f"{n / 1e6:.2f} M" if n >= 1e5 else f"{n / 1e3:.0f} k"


def count(n: float) -> str:
    """A count of draws: whole above 100, thousands spaced (12 000); 3 digits below."""
    return f"{n:,.0f}".replace(",", " ") if n >= 100 else f"{n:.3g}"


def env_steps(n: float) -> str:
    """Env steps where they may be few: in k or M from 10⁴ (as :func:`steps`), else counted."""
    return steps(n) if n >= 1e4 else count(n)


def share(p: float) -> str:
    """A share in per cent, 3 digits; a plain 0 for none."""
    return "0" if p == 0 else f"{p * 100:.3g} %"


def p_value(p: float) -> str:
    """A p value, 3 digits; below 0.001 only that it is."""
    return "< 0.001" if p < 0.001 else f"{p:.3g}"
