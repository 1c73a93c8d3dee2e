"""Rows of numbers for `--format json` and `--format csv`: what `vlatime fleet` and its
per-device capacity table both print."""

from __future__ import annotations

import csv
import io
import math
from typing import Any, Mapping, Sequence


def clean(v: Any) -> Any:
    """A value JSON can hold: None for a NaN or an infinity."""
    return None if isinstance(v, float) and not math.isfinite(v) else v


def csv_text(rows: Sequence[Mapping[str, Any]]) -> str:
    """`rows` as CSV, a column for every key in the order first met, floats to 10 digits."""
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=list(dict.fromkeys(k for r in rows for k in r)), lineterminator="\n")
    w.writeheader()
    for r in rows:
        w.writerow({k: f"{v:.10g}" if isinstance(v, float) else v for k, v in r.items()})
    return buf.getvalue()
