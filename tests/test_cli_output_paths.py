"""Every command that writes refuses an output it cannot write: exit 2, one line naming the file, before any work.

``/proc`` refuses new files even to root (for whom ``os.access`` says yes), and a folder
under it cannot be created: the two cases of an unwritable folder and of a missing
parent that cannot be made.
"""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from helpers import SAMPLES
from weave.atomic import check_writable, write_text
from weave.errors import InputError
from weave_sim.cli.main import main

PLAIN = str(SAMPLES / "plain.wif")
UNWRITABLE = ("/proc/weave-sim-test.{ext}", "/proc/weave-sim-missing/sub/x.{ext}")

pytestmark = pytest.mark.skipif(not os.path.isdir("/proc/self"), reason="needs /proc (Linux) as an unwritable folder")


def commands(ext_path):
    """(name, argv) of every writing command with its output at ``ext_path`` (a format string)."""
    any_file = PLAIN  # the output is checked before any input is parsed: an existing file suffices
    return [
        ("simulate", ["simulate", PLAIN, "-o", ext_path.format(ext="csv"), "--photons", "64"]),
        ("simulate --plot", ["simulate", PLAIN, "-o", "/tmp/ok.csv", "--plot", ext_path.format(ext="png")]),
        ("geometry", ["geometry", PLAIN, "-o", ext_path.format(ext="ply")]),
        ("geometry --preview", ["geometry", PLAIN, "-o", "/tmp/ok.ply", "--preview", ext_path.format(ext="png")]),
        ("drawdown", ["drawdown", PLAIN, "-o", ext_path.format(ext="png")]),
        ("fit", ["fit", any_file, "-o", ext_path.format(ext="json")]),
        ("fit --plot", ["fit", any_file, "-o", "/tmp/ok.json", "--plot", ext_path.format(ext="png")]),
        ("export", ["export", any_file, "--format", "md", "-o", ext_path.format(ext="md")]),
        ("compare", ["compare", any_file, any_file, "-o", ext_path.format(ext="d")]),
        ("run", ["run", PLAIN, "-o", ext_path.format(ext="d")]),
    ]


@pytest.mark.parametrize("where", UNWRITABLE)
@pytest.mark.parametrize("index", range(10))
def test01_unwritable_output_exits_2_with_one_line(capsys, tmp_path, monkeypatch, where, index):
    monkeypatch.chdir(tmp_path)  # a stage that got as far as writing would leave files here
    name, argv = commands(where)[index]
    rc = main(argv)
    out, err = capsys.readouterr()
    target = next(a for a in argv if a.startswith("/proc/"))
    assert rc == 2, (name, err)
    assert err.count("\n") == 1 and err.startswith("weave-sim: error: ") and target in err, (name, err)
    assert "cannot" in err and "Traceback" not in err
    assert not Path(target).exists() and list(tmp_path.iterdir()) == []
    assert not Path("/tmp/ok.csv").exists() and not Path("/tmp/ok.ply").exists()


def test02_probe_leaves_nothing_and_creatable_folders_pass(tmp_path):
    check_writable(tmp_path / "a.csv")
    check_writable(tmp_path / "new" / "deeper" / "a.csv")  # can be created: passes, nothing made
    check_writable(tmp_path / "out", folder=True)
    assert list(tmp_path.iterdir()) == []
    (tmp_path / "file").write_text("x")
    with pytest.raises(InputError, match="is a file, not a directory"):
        check_writable(tmp_path / "file", folder=True)
    with pytest.raises(InputError, match="not a folder"):
        check_writable(tmp_path / "file" / "a.csv")
    with pytest.raises(InputError, match="is a directory, not a file"):
        check_writable(tmp_path, section="-o")


@pytest.mark.parametrize("where", UNWRITABLE)
def test03_atomic_writer_turns_os_errors_into_input_errors(where):
    path = where.format(ext="txt")
    with pytest.raises(InputError) as exc:
        write_text(path, "x")
    assert path in str(exc.value) and "cannot write into" in str(exc.value)
