"""pywincalc (LBNL WinCalc, the engine behind WINDOW) run on a Klems file in a child process, for tests.

pywincalc's XML parser dereferences missing text and attributes: a file with an empty
``<Manufacturer>`` (the measured Mecho file) kills the interpreter with a segmentation
fault. Each call here therefore runs in its own process, and a crash is reported as
such instead of taking pytest down.
"""

from __future__ import annotations

import functools
import json
import subprocess
import sys

import pytest

_SCRIPT = r"""
import json, sys
import pywincalc
job = json.load(sys.stdin)
layer = pywincalc.parse_bsdf_xml_file(job["path"])
out = {"name": layer.product_name, "thickness_mm": layer.thickness, "openness": layer.permeability_factor,
       "emissivity_front": layer.emissivity_front, "ir_transmittance": layer.ir_transmittance}
system = pywincalc.GlazingSystem(solid_layers=[layer],
                                 bsdf_hemisphere=pywincalc.BSDFHemisphere.create(pywincalc.BSDFBasisType.FULL))
for method in ("PHOTOPIC", "SOLAR"):
    results = system.optical_method_results(method).system_results
    for face in ("front", "back"):
        side = getattr(results, face)
        out[f"{method}_{face}"] = {
            "T_dh": side.transmittance.direct_hemispherical, "T_dd": side.transmittance.direct_direct,
            "T_diff": side.transmittance.diffuse_diffuse, "R_dh": side.reflectance.direct_hemispherical,
            "R_diff": side.reflectance.diffuse_diffuse}
json.dump(out, sys.stdout)
"""


def wincalc(path) -> dict:
    """pywincalc's single-layer optical results for the Klems file ``path`` at normal incidence.

    Each file is computed once per test session (a copy of the cached result is returned).

    Returns
    -------
    dict
        ``name``, ``thickness_mm``, ``openness`` (permeability factor), ``emissivity_front``,
        ``ir_transmittance``, and per ``"PHOTOPIC_front"``, ``"PHOTOPIC_back"``,
        ``"SOLAR_front"``, ``"SOLAR_back"`` a dict of ``T_dh`` (direct-hemispherical),
        ``T_dd`` (direct-direct), ``T_diff`` (diffuse-diffuse), ``R_dh``, ``R_diff``.
    """
    pytest.importorskip("pywincalc")
    return json.loads(json.dumps(_wincalc(str(path))))


@functools.cache
def _wincalc(path: str) -> dict:
    run = subprocess.run([sys.executable, "-c", _SCRIPT], input=json.dumps({"path": str(path)}),
                         capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, (f"pywincalc failed on {path} (exit {run.returncode}"
                                 f"{', a crash' if run.returncode < 0 else ''}): {run.stderr[-2000:]}")
    return json.loads(run.stdout)
