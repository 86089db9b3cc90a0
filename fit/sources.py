"""One entry point for every sweep source: dispatch on the file suffix.

``.csv`` is SPEC.md's sweep layout (:func:`fit.sweep_csv.read_sweep`); ``.xml`` is an
LBNL Klems BSDF file (:func:`fit.klems.read_klems_sweep`).
"""

from __future__ import annotations

from pathlib import Path

from fit.data import SweepData
from weave.errors import InputError


def load_sweep(path, side: str = "T") -> SweepData:
    """Read side ``side`` ("T" or "R") of the sweep in ``path``, whatever its format.

    Raises
    ------
    InputError
        For a suffix no reader handles, or anything the reader rejects.
    """
    suffix = Path(path).suffix.lower()
    if suffix == ".csv":
        from fit.sweep_csv import read_sweep

        return read_sweep(path, side=side)
    if suffix == ".xml":
        from fit.klems import read_klems_sweep

        return read_klems_sweep(path, side=side)
    raise InputError(f"unknown sweep format {suffix or '(no suffix)'!r}: expected .csv (SPEC sweep) "
                     "or .xml (LBNL Klems BSDF)", file=str(path))
