"""Markdown and file-name helpers: escaping of names, safe slugs, number formatting, pipe tables."""

from __future__ import annotations

import math
import re
from collections.abc import Sequence
from typing import Any

__all__ = ["cell", "esc", "esc_prose", "fmt", "fmt_ci", "fmt_int", "fmt_p", "slug", "table"]

_SPECIAL = re.compile(r"([\\|*_`\[\]])")


def esc(text: Any) -> str:
    """`text` safe inside markdown prose and table cells: ``\\ | * _ ` [ ]`` escaped, ``<`` and ``>`` as entities,
    line breaks as spaces."""
    return _raw_esc(" ".join(str(text).split()))


def _raw_esc(s: str) -> str:
    s = s.replace("&", "&amp;").replace("<", "&lt;").replace(">", "&gt;")
    return _SPECIAL.sub(r"\\\1", s)


def esc_prose(text: str) -> str:
    """Like `esc`, but code spans (between backticks) are kept as they are."""
    parts = " ".join(str(text).split()).split("`")
    return "`".join(p if i % 2 else _raw_esc(p) for i, p in enumerate(parts))


def slug(text: Any, max_len: int = 80) -> str:
    """A safe file-name component: letters, digits, ``.``, ``_``, ``-`` only (others become ``-``)."""
    s = re.sub(r"[^A-Za-z0-9._-]+", "-", str(text)).strip(".-")[:max_len].strip(".-")
    return s or "x"


def _nan(x: Any) -> bool:
    try:
        return x is None or math.isnan(float(x))
    except (TypeError, ValueError):
        return True


def fmt(x: Any, digits: int = 2) -> str:
    """A number with `digits` decimals; an en dash for a missing value."""
    return "–" if _nan(x) else f"{float(x):.{digits}f}"


def fmt_int(x: Any) -> str:
    """A count or an integer-valued statistic (max, min of episodes)."""
    if _nan(x):
        return "–"
    v = float(x)
    return f"{int(v)}" if v == int(v) else f"{v:.2f}"


def fmt_p(p: Any) -> str:
    """A p-value with 3 significant digits (scientific below 0.001)."""
    if _nan(p):
        return "–"
    p = float(p)
    return f"{p:.3g}" if p >= 1e-3 else f"{p:.2e}"


def fmt_ci(ci: Sequence[float], digits: int = 2) -> str:
    """A 95% interval as ``[lo, hi]``."""
    lo, hi = ci
    if _nan(lo) or _nan(hi):
        return "–"
    return f"[{float(lo):.{digits}f}, {float(hi):.{digits}f}]"


def cell(x: Any) -> str:
    """A table cell: strings are taken as already-formatted markdown; other values are formatted."""
    if isinstance(x, str):
        return x
    if isinstance(x, (int,)) and not isinstance(x, bool):
        return str(x)
    return fmt(x)


def table(header: Sequence[str], rows: Sequence[Sequence[Any]], align: Sequence[str] | None = None) -> str:
    """A GitHub pipe table; `align` per column: 'l' or 'r' (default: first column left, others right)."""
    if align is None:
        align = ["l"] + ["r"] * (len(header) - 1)
    rule = ["---:" if a == "r" else ":---" for a in align]
    lines = ["| " + " | ".join(header) + " |", "| " + " | ".join(rule) + " |"]
    lines += ["| " + " | ".join(cell(x) for x in row) + " |" for row in rows]
    return "\n".join(lines)
