"""How the benchmarks write what they found: CSV tables, figure summaries, the machine's name.

Every benchmark CSV goes through :func:`write_rows`, so all share one dialect (a header row,
then one row per record, values as :mod:`csv` writes them: floats in full unless a format is
asked for) and are written whole or not at all (:func:`weave.atomic.write_text`, which also
makes the folder).
"""

from __future__ import annotations

import csv
import io
import os
import platform
from pathlib import Path

from weave.atomic import write_text


def write_rows(path, header, rows, float_format: str | None = None) -> Path:
    """Write a CSV of ``header`` and then ``rows`` (sequences in header order) to ``path``.

    ``float_format`` (e.g. ``".6g"``) formats the float values; None writes them in full.
    """
    buf = io.StringIO()
    w = csv.writer(buf)
    w.writerow(header)
    for row in rows:
        w.writerow([format(v, float_format) if float_format and isinstance(v, float) else v for v in row])
    write_text(path, buf.getvalue())
    return Path(path)


def write_records(path, records: list[dict], float_format: str | None = None, **extra) -> Path:
    """Write dicts sharing the first one's keys as a CSV, one row each; ``extra`` columns end every row."""
    keys = list(records[0])
    return write_rows(path, [*keys, *extra], ([*(r[k] for k in keys), *extra.values()] for r in records),
                      float_format)


def write_summary(path, figures: dict) -> Path:
    """Write a benchmark's figures as a two-column ``figure,value`` CSV, in the order given."""
    return write_rows(path, ["figure", "value"], figures.items())


def machine() -> str:
    """The processor (or architecture) and the CPUs this process may use, e.g. ``"x86_64, 2 CPUs"``."""
    cpus = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    return f"{platform.processor() or platform.machine()}, {cpus} CPUs"
