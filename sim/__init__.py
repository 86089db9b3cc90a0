"""sim: the Monte Carlo virtual gonioreflectometer (Mitsuba 3 + Dr.Jit).

Reads a :class:`weave.tile.Tile` and writes sweeps (CSV + sidecar JSON + EXR).
"""
