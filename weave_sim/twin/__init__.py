"""twin: where a fabric's simulation and its fitted models meet (above both ``sim`` and ``fit``).

- :mod:`weave_sim.twin.klems_fabric`: the fabric facts of a Klems export (T_b per patch from the
  sweep's tile, its thickness and title), handed to :func:`fit.export.export_klems`.
"""
