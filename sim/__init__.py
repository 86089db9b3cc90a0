"""sim: the Monte Carlo virtual gonioreflectometer (Mitsuba 3 + Dr.Jit).

Reads a :class:`weave.tile.Tile` (or a whole draft) and writes sweeps (CSV + sidecar JSON + EXR).
Importing the package does not start Mitsuba; :func:`simulate_draft` does, with the variant asked for.

The library calls
-----------------
simulate_draft(draft_or_path, options=None, **sweep) -> SweepResult
    A draft's sweep: WIF -> tile -> scene -> sweep (:mod:`sim.pipeline`); how it runs (side,
    budget, seed, time limit, ...) in a :class:`SweepOptions` or as its fields' keywords.
prepare_fabric(draft_or_path, ...) -> PreparedFabric
    Its first half (draft, optics, tile, scene), to trace one fabric more than once.
SweepResult.write(path)
    The sweep CSV, its sidecar JSON and the EXR image (:mod:`sim.sweepfile`).
read_sweep(path) -> SweepFile
    A sweep CSV (simulated or measured) and its sidecar, as ``fit`` reads it.

They are loaded on first use, so that a light submodule (``sim.hg``, which ``fit`` and the fit's
worker processes import) does not load the pipeline, the geometry and scipy with it.
"""

from __future__ import annotations

import importlib

#: Each library call by the module that holds it.
_HOMES = {"simulate_draft": "sim.pipeline", "prepare_fabric": "sim.pipeline", "PreparedFabric": "sim.pipeline",
          "SweepOptions": "sim.sweep", "SweepResult": "sim.sweep", "SweepFile": "sim.sweepfile",
          "read_sweep": "sim.sweepfile"}
__all__ = list(_HOMES)


def __getattr__(name: str):
    if name in _HOMES:
        return getattr(importlib.import_module(_HOMES[name]), name)
    raise AttributeError(f"module 'sim' has no attribute {name!r}")
