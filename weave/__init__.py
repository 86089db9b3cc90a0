"""weave: WIF reading and writing, drafts and their analysis, periodic yarn geometry.

The lowest layer of weave-sim: it knows nothing about light. ``sim`` builds on it.
"""
