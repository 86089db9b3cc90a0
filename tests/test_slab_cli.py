"""``weave-sim slab``: output contract and bad input."""

from __future__ import annotations

import json

import numpy as np

from weave_sim.cli.main import main


def test01_json_output_has_the_contract_fields(mi, capsys):
    rc = main(["slab", "--optical-depth", "1", "--albedo", "0.9", "--g", "0.5", "--incidence", "30",
               "--photons", "20000", "--seed", "3", "--json"])
    assert rc == 0
    res = json.loads(capsys.readouterr().out)
    for key in ("R", "T", "T_b", "A", "R_stderr", "T_stderr"):
        assert key in res and np.isfinite(res[key])
    # exact up to float32 and the surface offset (~3e-5 mm of medium skipped on entry)
    assert abs(res["T_b"] / np.exp(-1 / np.cos(np.radians(30))) - 1) < 1e-4
    assert 0 < res["R"] < 1 and res["T_b"] < res["T"] < 1
    err = np.sqrt(res["R_stderr"] ** 2 + res["T_stderr"] ** 2 + res["A_stderr"] ** 2)
    assert abs(res["R"] + res["T"] + res["A"] - 1) < 4 * err + 1e-3


def test02_plain_output_and_repeatability(mi, capsys):
    args = ["slab", "--optical-depth", "2", "--albedo", "0.5", "--g", "0", "--photons", "5000", "--seed", "1"]
    assert main(args) == 0
    first = capsys.readouterr().out
    assert main(args) == 0
    assert capsys.readouterr().out.split("[")[0] == first.split("[")[0]  # same numbers (timing aside)
    assert first.startswith("R = ")


def test03_bad_input_is_one_line_and_exit_2(mi, capsys):
    for bad in (["--optical-depth", "-1", "--albedo", "0.5", "--g", "0"],
                ["--optical-depth", "1", "--albedo", "1.5", "--g", "0"],
                ["--optical-depth", "1", "--albedo", "0.5", "--g", "1"],
                ["--optical-depth", "1", "--albedo", "0.5", "--g", "0", "--incidence", "95"]):
        assert main(["slab", *bad]) == 2
        err = capsys.readouterr().err.strip()
        assert err.startswith("weave-sim: error:") and "\n" not in err
