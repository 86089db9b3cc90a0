"""One entry point for every sweep source: dispatch on the file suffix.

``.csv`` is SPEC.md's sweep layout (:func:`fit.sweep_csv.read_sweep_data`); ``.xml`` is an
LBNL Klems BSDF file (:func:`fit.klems.read_klems_sweep`).
"""

from __future__ import annotations

from pathlib import Path

from fit.sweep_csv import read_sweep_data
from fit.sweep_data import SweepData
from weave.errors import InputError


def load_sweep(path, side: str = "T", incidence_max_deg: float | None = None) -> SweepData:
    """Read side ``side`` ("T" or "R") of the sweep in ``path``, whatever its format.

    ``incidence_max_deg`` keeps only light directions at most that far from the normal
    (incidence = 90° − light elevation), e.g. 50 for the part of a Klems file a
    gonioreflectometer with light elevations from 40° would see.

    Raises
    ------
    InputError
        For a suffix no reader handles, or anything the reader rejects.
    """
    suffix = Path(path).suffix.lower()
    if suffix == ".csv":
        data = read_sweep_data(path, side=side)
        if incidence_max_deg is None:
            return data
        keep = 90.0 - data.light_elevation_deg <= incidence_max_deg + 1e-9
        if not keep.any():
            raise InputError(f"no light direction within {incidence_max_deg}° of the normal", file=str(path),
                             section="--incidence-max")
        return data.subset(keep)
    if suffix == ".xml":
        from fit.klems import read_klems_sweep

        return read_klems_sweep(path, side=side, incidence_max_deg=incidence_max_deg)
    raise InputError(f"unknown sweep format {suffix or '(no suffix)'!r}: expected .csv (SPEC sweep) "
                     "or .xml (LBNL Klems BSDF)", file=str(path))
