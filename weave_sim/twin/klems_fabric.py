"""The fabric facts of a Klems export, from the tile of the sweep a fit was made from.

A Klems file needs the ballistic (unscattered) transmittance T_b averaged over each of its
145 incident patches, including normal incidence, which the OGM-3 sweep does not visit. It
is computed the way the sweep computed it, from the same tile:
:func:`sim.ballistic.ballistic_transmittance` (a deterministic ray lattice, no Monte Carlo
noise) at the patches' quadrature points, on the draft and yarn optics the sweep's sidecar
records. :func:`fabric_for_export` finds that record from a PARAMS.json's source: the sweep
CSV's sidecar (``fabric.file``, ``parameters.optics``, ``parameters.tile``), or, for a fit to
a Klems file, that file's own ``Material`` block (thickness, openness), whose matrices
already hold the direct part. The facts go to :func:`fit.export.export_klems` as data.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from fit.klems import patch_average, read_klems
from fit.klems_basis import FULL, KlemsBasis
from fit.klems_fabric import ExportFabric
from sim.ballistic import BALLISTIC_CUTOFF, ballistic_transmittance
from sim.pipeline import prepare_fabric
from sim.sweepfile import SIDECAR_BALLISTIC, SIDECAR_FABRIC, T_B, read_sidecar
from weave.errors import InputError
from weave.frame import direction

#: Lattice rays per quadrature direction and directions per patch. Against 16384 rays on
#: 6 × 6 points (plain.wif): 2048 on 3 × 3 stay within 1.1e-3 of T_b in every patch and
#: 1.5e-4 at normal incidence, at a twentieth of the cost (4096 on 4 × 4: 2.3e-4, 4e-5).
PATCH_BALLISTIC_RAYS = 2048
PATCH_BALLISTIC_QUADRATURE = (3, 3)



def resolve_source(source: str, params_path) -> Path | None:
    """The source file as recorded, or relative to the PARAMS.json's folder; None when neither exists."""
    if not source:
        return None
    candidates = [Path(source)]
    if params_path is not None and not Path(source).is_absolute():
        candidates.append(Path(params_path).parent / source)
    return next((c for c in candidates if c.is_file()), None)


def patch_ballistic(scene, basis: KlemsBasis = FULL, quadrature: tuple[int, int] = PATCH_BALLISTIC_QUADRATURE,
                    rays_per_light: int = PATCH_BALLISTIC_RAYS) -> np.ndarray:
    """T_b averaged over each front-incident Klems patch of a tracer scene, (n,)."""
    return patch_average(lambda dirs: ballistic_transmittance(scene, dirs, rays_per_light, BALLISTIC_CUTOFF),
                         basis, quadrature)


def fabric_ballistic(wif, optics: dict | None = None, variant: str | None = None,
                     tile_check: dict | None = None, basis: KlemsBasis = FULL) -> tuple[np.ndarray, float, str]:
    """T_b per Klems patch, the tile thickness (mm) and the title of a draft with the given yarn optics.

    Parameters
    ----------
    wif : str or Path
    optics : dict, optional
        ``{"warp": {...}, "weft": {...}}`` as the sidecar records them.
    tile_check : dict, optional
        The sidecar's ``parameters.tile``: the rebuilt tile must have its period and z range
        (else the draft changed since the sweep, and the ballistic part would not be the
        sweep's).

    Raises
    ------
    InputError
        A missing draft, or a tile that differs from the sweep's.
    """
    fabric = prepare_fabric(wif, optics=optics, variant=variant)
    tile = fabric.tile
    if tile_check:
        for key, now in (("period_mm", tile.period), ("z_range_mm", tile.z_range)):
            then = tile_check.get(key)
            if then is not None and not np.allclose(np.asarray(then, dtype=float), np.asarray(now, dtype=float),
                                                    rtol=1e-6, atol=1e-9):
                raise InputError(f"the draft's tile no longer matches the sweep's ({key} {list(now)} against "
                                 f"{list(then)}): simulate it again, or give the draft the sweep was made from",
                                 file=str(wif), section="--fabric")
    thickness = float(tile.z_range[1] - tile.z_range[0])
    return patch_ballistic(fabric.scene, basis), thickness, fabric.draft.title or Path(wif).stem


def fabric_for_export(source: str, params_path=None, wif=None, variant: str | None = None) -> ExportFabric:
    """The fabric facts for a Klems export of a fit whose data came from ``source``.

    Parameters
    ----------
    source : str
        The PARAMS.json's ``source.file``: a sweep CSV or a Klems XML.
    params_path : str or Path, optional
        The PARAMS.json (a relative source is also looked for beside it).
    wif : str or Path, optional
        The draft, when the sidecar's ``fabric.file`` has moved (or to override it).

    Raises
    ------
    InputError
        A sweep with a ballistic record whose draft cannot be found (give ``wif``).
    """
    found = resolve_source(source, params_path)
    stem = Path(source).stem if source else ""
    if found is None:
        if wif is None:
            return ExportFabric(name=stem, warnings=[
                f"the fit's source {source or '(none recorded)'} is not found: the ballistic (unscattered) part and "
                "the thickness are unknown, the file holds the fitted model only (give --fabric FABRIC.wif)"])
        sidecar = {}
    elif found.suffix.lower() == ".xml":
        bsdf = read_klems(found)
        thickness = _number(bsdf.meta.get("Thickness"))
        openness = _number(bsdf.meta.get("PermeabilityFactor") or bsdf.meta.get("EffectiveOpennessFraction"))
        return ExportFabric(name=bsdf.name or stem, thickness_mm=thickness, openness=openness,
                            note=f"fitted to {found.name}, whose matrices hold the direct part")
    else:
        sidecar = read_sidecar(found)
    records = sidecar.get(SIDECAR_BALLISTIC) or []
    fabric = sidecar.get(SIDECAR_FABRIC) or {}
    parameters = sidecar.get("parameters") or {}
    has_ballistic = any(float(r.get(T_B, 0.0) or 0.0) > 0.0 for r in records)
    if wif is None and not has_ballistic:
        return ExportFabric(name=fabric.get("title") or stem,
                            note=f"fitted to {Path(source).name}, which has no ballistic record (measured)")
    wif = wif or fabric.get("file")
    if not wif or not Path(wif).is_file():
        raise InputError(f"the sweep's draft {wif or '(not recorded)'} is not found, and the ballistic "
                         "(unscattered) part of the Klems file is computed from it: give --fabric FABRIC.wif",
                         file=str(found) if found else source, section="fabric.file")
    ballistic, thickness, title = fabric_ballistic(wif, parameters.get("optics"), variant,
                                                   parameters.get("tile") if found else None)
    return ExportFabric(name=fabric.get("title") or title, thickness_mm=thickness, ballistic=ballistic,
                        openness=float(ballistic[0]),
                        note=f"ballistic part T_b per patch from the tile of {Path(wif).name} "
                             f"(normal incidence {ballistic[0]:.4f}), thickness {thickness:.4g} mm from the tile")


#: Polar angles (degrees) of a render's ballistic table (:func:`ballistic_table`), and the
#: azimuths averaged at each: T_b is linear in ϑ between them in the plugin. On plain.wif at 50°
#: the azimuth mean over 8, 12, 24 and 72 azimuths is 0.1435, 0.1355, 0.1340, 0.1340 (the gaps
#: line up at 0° and 90°): 24 have converged.
TABLE_ANGLES_DEG = (0, 10, 20, 30, 40, 50, 60, 70, 80, 85, 89.5)
TABLE_AZIMUTHS = 24


def ballistic_table(params_path, variant: str | None = None, wif=None) -> str:
    """The ``weave_bsstdf`` plugin's ballistic table ``"ϑ:T_b, ..."`` for a transmission fit, from the
    tile of the sweep it was fitted to (azimuth-averaged T_b of :func:`sim.ballistic.ballistic_transmittance`
    at :data:`TABLE_ANGLES_DEG`); "" for a fit to measured data (its direct part is in the fitted
    data, not separable) or where the draft is not found (then say so with ``wif``).
    """
    from fit.params_file import read_params_doc

    source = (read_params_doc(params_path).get("source") or {}).get("file", "")
    found = resolve_source(source, params_path)
    if found is None or found.suffix.lower() == ".xml":
        return ""
    sidecar = read_sidecar(found)
    wif = wif or (sidecar.get(SIDECAR_FABRIC) or {}).get("file")
    if not wif or not Path(wif).is_file():
        return ""
    fabric = prepare_fabric(wif, optics=(sidecar.get("parameters") or {}).get("optics"), variant=variant)
    elevation = 90.0 - np.asarray(TABLE_ANGLES_DEG, dtype=float)  # the elevation (docs/formats.md) from the sample plane
    dirs = direction(elevation[:, None], np.arange(TABLE_AZIMUTHS) * (360.0 / TABLE_AZIMUTHS)).reshape(-1, 3)
    t_b = ballistic_transmittance(fabric.scene, dirs, PATCH_BALLISTIC_RAYS, BALLISTIC_CUTOFF)
    t_b = t_b.reshape(-1, TABLE_AZIMUTHS).mean(axis=1)
    return ", ".join(f"{a:g}:{min(max(t, 0.0), 1.0):.6g}" for a, t in zip(TABLE_ANGLES_DEG, t_b))


def _number(text) -> float | None:
    try:
        value = float(text)
    except (TypeError, ValueError):
        return None
    return value if math.isfinite(value) else None
