"""The ``weave-sim`` command line: a thin layer over ``weave``, ``sim`` and ``fit``."""
