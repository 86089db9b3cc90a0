"""A Klems block seen through another instrument's layout (the OGM-3 sweep by default).

Each configuration of the preset (light and camera direction in the sample frame of docs/formats.md, light
on +z) takes the value of the Klems patch pair it falls in: the Klems BSDF is piecewise
constant over its patches, exactly as Radiance evaluates it, so a 2°-step camera arc
shows 10°–15° steps. Nothing is interpolated: the resampled sweep carries no more
angular detail than the file. Back blocks use the turned-over frame of
:func:`fit.klems.read_klems_sweep`.
"""

from __future__ import annotations

import numpy as np

from fit.sweep_data import SweepData
from fit.klems import KlemsBSDF, read_klems, vector_patches
from sim.presets import Preset, load_preset


def resample_klems(bsdf: KlemsBSDF | str, side: str = "T", face: str = "front", wavelength: str = "visible",
                   preset="ogm3") -> SweepData:
    """One block of a Klems file on the layout of ``preset``.

    Parameters
    ----------
    bsdf : KlemsBSDF or path
    side : {"T", "R"}
    face : {"front", "back"}
    wavelength : str
    preset : str or sim.presets.Preset
        A preset name, a preset JSON path or a loaded preset.

    Returns
    -------
    SweepData
        In the preset's row order (light elevation, light azimuth, camera elevation,
        camera azimuth); ``meta`` names the patches each point came from.
    """
    if not isinstance(bsdf, KlemsBSDF):
        bsdf = read_klems(bsdf)
    layout = preset if isinstance(preset, Preset) else load_preset(preset)
    matrix = bsdf.block(side, face, wavelength)
    turned = face == "back"
    rows = layout.rows(side)
    light_dirs, camera_dirs = rows["incident"], rows["outgoing"]
    inc = vector_patches(bsdf.basis, light_dirs, "incident", turned)
    out = vector_patches(bsdf.basis, camera_dirs, "outgoing", turned)
    meta = dict(format="LBNL BSDF XML resampled", preset=layout.name, material=bsdf.name,
                block=(side, face, wavelength.lower()), incident_patch=inc, outgoing_patch=out)
    return SweepData(incident=light_dirs, outgoing=camera_dirs, value=matrix[out, inc].copy(), stderr=None,
                     clipped=np.zeros(len(inc), dtype=bool), side=side,
                     light_elevation_deg=rows["light_elevation_deg"], light_azimuth_deg=rows["light_azimuth_deg"],
                     camera_elevation_deg=rows["camera_elevation_deg"], camera_azimuth_deg=rows["camera_azimuth_deg"],
                     source=bsdf.source, meta=meta)
