"""fit: macroscopic BSSTDF models and their fitting (nlopt) to simulated or measured sweeps.

Reads sweep files (SPEC.md CSV layout) and LBNL Klems BSDF XML. Of ``sim`` it uses only the
numpy-only pieces that both stages must share: the instrument's peak kernel (``sim.instrument``)
and the sweep presets (``sim.presets``, to put Klems data on the OGM-3 layout); it never starts
Mitsuba.
"""
