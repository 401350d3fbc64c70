"""Number and flag formatting shared by the report's tables (one spelling of "n/a" and "**no**")."""
from __future__ import annotations

import math
import re


def num(x, scale=1.0, digits=2, unit=""):
    """``scale * x`` with ``digits`` decimals and ``unit``; "n/a" for None, NaN or inf."""
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return "n/a"
    return "%.*f%s" % (digits, scale * x, unit)


def met(cond):
    """A target's "met" cell: yes, **no** (bold, so a miss stands out), or n/a when unknown."""
    return "n/a" if cond is None else ("yes" if cond else "**no**")


def slug(text):
    """A file-name-safe form of a run name or link profile."""
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", str(text)).strip("_") or "run"
