"""One entry point for every sweep source: dispatch on the file suffix or the object.

``.csv`` is docs/formats.md's sweep layout (:func:`fit.sweep_csv.read_sweep_data`); ``.xml`` is an
LBNL Klems BSDF file (:func:`fit.klems.read_klems_sweep`).
"""

from __future__ import annotations

from pathlib import Path

from fit.sweep_csv import read_sweep_data, sweep_data
from fit.sweep_data import SweepData
from sim.sweepfile import SweepFile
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
        return within_incidence(read_sweep_data(path, side=side), incidence_max_deg)
    if suffix == ".xml":
        from fit.klems import read_klems, read_klems_sweep
        from fit.klems_content import warn_if_model

        bsdf = read_klems(path)
        warn_if_model(bsdf, side=side)
        return read_klems_sweep(bsdf, side=side, incidence_max_deg=incidence_max_deg)
    raise InputError(f"unknown sweep format {suffix or '(no suffix)'!r}: expected .csv (sweep layout) "
                     "or .xml (LBNL Klems BSDF)", file=str(path))


def sweep_source(sweep, side: str = "T", incidence_max_deg: float | None = None) -> SweepData:
    """One side of a sweep given in any form a caller may hold.

    Parameters
    ----------
    sweep : SweepData, sim.sweepfile.SweepFile, sim.sweep.SweepResult, str or Path
        Data as the fitters see them (returned as they are; ``side`` and ``incidence_max_deg``
        must then be left alone: subset the data instead), a sweep table read by
        :func:`sim.sweepfile.read_sweep`, a sweep just simulated (anything with
        ``as_sweep_file()``), or a ``.csv`` / ``.xml`` file (:func:`load_sweep`).
    side : {"T", "R"}
    incidence_max_deg : float, optional, degrees

    Raises
    ------
    InputError
        A missing file, an unknown format, a side the sweep lacks, or a filter on a SweepData.
    """
    if isinstance(sweep, SweepData):
        if incidence_max_deg is not None:
            raise InputError("incidence_max_deg applies when reading a sweep; subset the SweepData instead",
                             section="--incidence-max")
        return sweep
    if hasattr(sweep, "as_sweep_file"):
        sweep = sweep.as_sweep_file()
    if isinstance(sweep, SweepFile):
        return within_incidence(sweep_data(sweep, side), incidence_max_deg)
    if not Path(sweep).is_file():
        raise InputError("no such file", file=str(sweep))
    return load_sweep(sweep, side=side, incidence_max_deg=incidence_max_deg)


def within_incidence(data: SweepData, incidence_max_deg: float | None) -> SweepData:
    """The points whose light is at most ``incidence_max_deg`` from the normal (all when None)."""
    if incidence_max_deg is None:
        return data
    keep = 90.0 - data.light_elevation_deg <= incidence_max_deg + 1e-9
    if not keep.any():
        raise InputError(f"no light direction within {incidence_max_deg}° of the normal", file=data.source or None,
                         section="--incidence-max")
    return data.subset(keep)
