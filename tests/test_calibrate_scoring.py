"""The calibration's scoring beside the baselines and its free set: the twin's score with its own Monte Carlo
noise and the verdict it allows, the weft's own albedo, the command's default free set (the benchmark's), and the
benchmark's cross-validation of the free set. No calibration runs here at full size: constructed scores, the
draft mapping, and a cross-validation with the calibration replaced."""

from __future__ import annotations

import sys

import numpy as np
import pytest

from helpers import REPO


def test01_the_commands_default_free_set_is_the_benchmarks(capsys):
    """One free set: bench/bench_calibrate.py's FREE is the calibration's DEFAULT_FREE (fill, flattening and the fuzz
    among them) and the command's --help shows it; fails if either is redefined on its own."""
    sys.path.insert(0, str(REPO))
    from bench import bench_calibrate
    from weave_sim.cli.main import main
    from weave_sim.twin.calibrate import DEFAULT_FREE, calibrate

    assert bench_calibrate.FREE is DEFAULT_FREE
    assert {"fill", "flattening", "fuzz_depth", "fuzz_height"} <= set(DEFAULT_FREE)
    assert calibrate.__kwdefaults__["free"] is DEFAULT_FREE
    assert main(["calibrate", "--help"]) == 0
    help_text = "".join(capsys.readouterr().out.split())  # argparse wraps the list anywhere
    assert f"(default{','.join(DEFAULT_FREE)})" in help_text
