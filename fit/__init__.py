"""fit: macroscopic BSSTDF models and their fitting (nlopt) to simulated or measured sweeps.

Reads sweep files (SPEC.md CSV layout) and LBNL Klems BSDF XML; never imports ``sim``.
"""
