"""fit: macroscopic BSSTDF models and their fitting (nlopt) to simulated or measured sweeps.

Reads sweep files (SPEC.md CSV layout) and LBNL Klems BSDF XML. Of ``sim`` it uses only the
numpy instrument model (``sim.instrument``), so that both stages share one peak kernel; it never
starts Mitsuba.
"""
