"""How the benchmarks write what they found: CSV tables, figure summaries, the machine's name.

Every benchmark CSV goes through :func:`write_rows`, so all share one dialect (a header row,
then one row per record, values as :mod:`csv` writes them: floats in full unless a format is
asked for) and are written whole or not at all (:func:`weave.atomic.write_text`, which also
makes the folder).

Every CSV also says when, where and under what load it was made: :func:`write_rows` ends each row
with the columns of :func:`stamp` (``date``, ``machine``, ``load``) that the benchmark does not
write itself. The load is the 1-minute load average when this module was imported and when the
file is written, so a benchmark imports this module before its work starts.
"""

from __future__ import annotations

import csv
import datetime
import io
import os
import platform
from pathlib import Path

from weave.atomic import write_text


def load_average() -> float:
    """The 1-minute load average now (NaN where the system has none)."""
    return os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")


#: The 1-minute load average when this module was first imported: the start of the benchmark.
LOAD_AT_START = load_average()


def stamp(header=()) -> dict:
    """The run's columns that ``header`` lacks: ``date`` (now, ISO 8601 in UTC, to the minute),
    ``machine`` (:func:`machine`) and ``load`` (``"start-end"``, e.g. ``"1.2-1.9"``: the 1-minute load
    average at :data:`LOAD_AT_START` and now). A header with any column named ``load...`` (a benchmark
    that records its own load, e.g. ``load_start``, ``load_end``) gets no ``load``."""
    have = set(header)
    columns = {}
    if "date" not in have:
        columns["date"] = datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%dT%H:%MZ")
    if "machine" not in have:
        columns["machine"] = machine()
    if not any(str(h).startswith("load") for h in have):
        columns["load"] = f"{LOAD_AT_START:.1f}-{load_average():.1f}"
    return columns


def write_rows(path, header, rows, float_format: str | None = None) -> Path:
    """Write a CSV of ``header`` and then ``rows`` (sequences in header order) to ``path``, each row
    ended by the :func:`stamp` columns the header lacks.

    ``float_format`` (e.g. ``".6g"``) formats the float values; None writes them in full.
    """
    header = list(header)
    run = stamp(header)
    buf = io.StringIO()
    w = csv.writer(buf)
    w.writerow([*header, *run])
    for row in rows:
        w.writerow([*(format(v, float_format) if float_format and isinstance(v, float) else v for v in row),
                    *run.values()])
    write_text(path, buf.getvalue())
    return Path(path)


def earlier_rows(path, header) -> list:
    """The rows of an earlier CSV at ``path`` in ``header`` order (a column it lacks: empty); none without the
    file. For benchmarks that keep their earlier runs' rows beside a new run's (``header`` then names the stamp
    columns too)."""
    path = Path(path)
    if not path.is_file():
        return []
    with open(path, newline="") as fh:
        return [[r.get(k) or "" for k in header] for r in csv.DictReader(fh)]


def write_records(path, records: list[dict], float_format: str | None = None, **extra) -> Path:
    """Write dicts sharing the first one's keys as a CSV, one row each; ``extra`` columns end every row."""
    keys = list(records[0])
    return write_rows(path, [*keys, *extra], ([*(r[k] for k in keys), *extra.values()] for r in records),
                      float_format)


def write_summary(path, figures: dict) -> Path:
    """Write a benchmark's figures as a ``figure,value`` CSV, in the order given (then :func:`stamp`'s columns)."""
    return write_rows(path, ["figure", "value"], figures.items())


def machine() -> str:
    """The processor (or architecture) and the CPUs this process may use, e.g. ``"x86_64, 2 CPUs"``."""
    cpus = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    return f"{platform.processor() or platform.machine()}, {cpus} CPUs"
