"""weave-sim's upper layers, under one project namespace.

``weave``, ``sim`` and ``fit`` are top-level packages (the draft, the virtual
gonioreflectometer, the macroscopic models); what builds on all three lives here:

- :mod:`weave_sim.twin`: calibration of a draft to a measured fabric (drives ``sim``, scores with ``fit``);
- :mod:`weave_sim.render`: the fitted models in Mitsuba 3 (the ``weave_bsstdf`` plugin, curtain and swatch);
- :mod:`weave_sim.catalogue`: many fabrics through every stage on Dask, into a static site;
- :mod:`weave_sim.cli`: the ``weave-sim`` command, a thin layer over the library.

The layers depend one way, weave → sim → fit → twin → render → catalogue → cli, a contract the tests check.
"""
