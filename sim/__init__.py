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
"""

from sim.pipeline import PreparedFabric, prepare_fabric, simulate_draft
from sim.sweep import SweepOptions, SweepResult
from sim.sweepfile import SweepFile, read_sweep

__all__ = ["simulate_draft", "prepare_fabric", "PreparedFabric", "SweepOptions", "SweepResult", "SweepFile",
           "read_sweep"]
