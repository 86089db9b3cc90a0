"""``weave-sim run``'s pipeline on every real draft and every sample: time, where it went, memory.

For each well-formed draft in ``../shared/data/wif`` (``malformed_*`` skipped) and each sample
in ``wif_samples/``, in a fresh process of its own (so that one draft's memory is not the
next one's): :func:`sim.simulate_draft` at the run command's default error (0.03),
:func:`fit.fit_sweep` with ``model="auto"`` and the Klems export with the tile's ballistic part
(:func:`weave_sim.twin.klems_fabric.fabric_for_export`, :func:`fit.export.export_klems`), as ``weave-sim
run`` does, through the library, inside :func:`weave.last_build.reusing` as ``run`` (so the Klems
export reuses the sweep's tile and scene; run's pictures and tables are not counted: with ``--cli``
each draft is also timed through ``weave-sim run`` itself, in a process of its own, pictures and all).
Per draft it records the repeat, the tile's triangles and tolerance, the total time and its
parts (Mitsuba start + reading, geometry, scene build, JIT, tracing, ballistic, fit, Klems), the
peak resident memory (the child's ``ru_maxrss``) beside the estimate of :mod:`sim.budget`,
the error reached, and what stopped a draft that did not finish (a refusal's one line, or
the memory guard). A watchdog kills a child whose resident memory passes ``--kill-gb``
(default 12), so a runaway draft cannot take the machine with it.

Goals: each draft <= 60 s on the 2-core machine (30 s aimed for), peak <= 4 GB.
Writes ``bench/results/bench_real_drafts.csv`` and a chart ``bench_real_drafts.png``.

With ``--baseline REV`` each draft is also run, just before, on the code of the commit REV
(``git archive`` into a temporary folder, imported ahead of the working tree), so that a change's
before and after meet the same load; the ``code`` column says which code made a row (``baseline
REV`` or ``HEAD SHA``, the working tree at that commit). With ``--append`` the CSV keeps the rows of
earlier runs (each with its date) and gains this run's; the chart shows this run's.

Usage::

    .venv/bin/python bench/bench_real_drafts.py [--rel-error 0.03] [--only NAME ...] [--cli] [--out bench/results]
                                                [--baseline REV] [--append]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
DATA = REPO.parent / "shared" / "data" / "wif"
GOAL_S, AIM_S, GOAL_GB = 60.0, 30.0, 4.0
STAGES = ("start+read", "geometry", "scene", "JIT", "tracing", "ballistic", "fit", "klems")


def drafts(only=()) -> list[Path]:
    """The real drafts (well-formed ones) and the samples, in that order."""
    real = sorted(p for p in DATA.glob("*.wif") if not p.name.startswith("malformed_")) if DATA.is_dir() else []
    paths = real + sorted((REPO / "wif_samples").glob("*.wif"))
    return [p for p in paths if not only or any(o in p.name for o in only)]


def one(path: Path, rel_error: float, max_seconds: float | None, code: Path = REPO) -> dict:
    """Run one draft in this process on the packages in ``code``; the figures as a dict (the child's side)."""
    import warnings

    sys.path.insert(0, str(code))
    import fit
    from sim import simulate_draft
    from fit.selection import MACHINE_WORKERS
    from sim.budget import peak_bytes
    from weave.errors import InputError
    from weave.last_build import reusing

    row = {"draft": path.name, "source": "sample" if path.parent.name == "wif_samples" else "real",
           "load_start": os.getloadavg()[0]}
    t0 = time.perf_counter()
    with warnings.catch_warnings(record=True) as caught, reusing():  # one tile and scene, as run builds them
        warnings.simplefilter("always")
        try:
            result = simulate_draft(path, rel_error=rel_error, max_seconds=max_seconds)
        except InputError as exc:
            row.update(status="refused", message=str(exc).splitlines()[0], total_s=time.perf_counter() - t0)
            row["warnings"] = " | ".join(str(w.message).splitlines()[0] for w in caught)
            return row
        sweep_s = time.perf_counter() - t0
        folder = tempfile.mkdtemp()
        sweep_csv = Path(folder) / "sweep.csv"
        result.write(sweep_csv)  # the fit reads the file, as run's does: its PARAMS.json names it for Klems
        t1 = time.perf_counter()
        fitted = fit.fit_sweep(sweep_csv, model="auto", workers=MACHINE_WORKERS)  # as run fits
        fit_s = time.perf_counter() - t1
        klems_s = klems_stage(fitted, Path(folder))
    t = result.timings
    tile = result.meta["parameters"]["tile"]
    fab = result.meta["fabric"]
    parts = {"start+read": t.get("start", 0.0) + t.get("read", 0.0), "geometry": t.get("geometry", 0.0),
             "scene": t.get("scene", 0.0), "JIT": t["jit"], "tracing": t["tracing"], "ballistic": t["ballistic"],
             "fit": fit_s, "klems": klems_s}
    from weave.analysis import minimal_repeat
    from weave.wif import read_wif

    draft = read_wif(path)
    ends, picks = minimal_repeat(draft, draft.interlacement())
    row.update(status="ok" if result.converged else "incomplete", message="",
               repeat=f"{ends}x{picks}", triangles=tile["triangles"], tolerance_mm=tile["tolerance_mm"],
               thinnest_mm=float(min(draft.warp_thickness_mm.min(), draft.weft_thickness_mm.min())),
               cover=fab.get("cover"), optical_depth=fab.get("optical_depth"),
               median_rel_error=result.median_rel_error, batches=result.batches, photons=result.photons,
               segments=result.meta.get("segments"), model=str(getattr(getattr(fitted, "model", ""), "name", "")),
               fit_success=bool(getattr(fitted, "success", False)),
               total_s=sweep_s + fit_s + klems_s, **{f"{k}_s": v for k, v in parts.items()},
               estimated_peak_gb=peak_bytes(tile["triangles"]) / 2**30,
               warnings=" | ".join(str(w.message).splitlines()[0] for w in caught))
    return row


def klems_stage(fitted, folder: Path) -> float:
    """Seconds of run's Klems export of ``fitted`` (the tile's T_b per patch included); removes ``folder``."""
    import shutil

    from fit.export import export_klems, klems_source, load_records
    from weave_sim.twin.klems_fabric import fabric_for_export

    params = folder / "params.json"
    fitted.write(params)
    t0 = time.perf_counter()
    records = load_records([params])
    facts = fabric_for_export(*klems_source(records))
    assert facts.ballistic is not None, facts.warnings  # the tile was traced, as run's export does
    export_klems(records, folder / "klems.xml", facts=facts)
    seconds = time.perf_counter() - t0
    shutil.rmtree(folder)
    return seconds


def _rss_gb(pid: int) -> float:
    try:
        with open(f"/proc/{pid}/status") as fh:
            for line in fh:
                if line.startswith("VmRSS"):
                    return int(line.split()[1]) / 2**20
    except OSError:
        pass
    return 0.0


def run_child(path: Path, rel_error: float, max_seconds, kill_gb: float, timeout_s: float, code: Path = REPO) -> dict:
    """One draft in a child process (on the packages in ``code``) under a memory watchdog; its row with ``peak_gb``."""
    with tempfile.NamedTemporaryFile(suffix=".json", delete=False) as tmp:
        out = Path(tmp.name)
    cmd = [sys.executable, str(Path(__file__).resolve()), "--child", str(path), "--rel-error", str(rel_error),
           "--json", str(out), "--code", str(code)] + (["--max-seconds", str(max_seconds)] if max_seconds is not None else [])
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    start, killed = time.perf_counter(), ""
    while True:  # wait4, not poll: it reaps the child with its own resource usage (peak RSS)
        pid, status, usage = os.wait4(proc.pid, os.WNOHANG)
        if pid:
            break
        if not killed and _rss_gb(proc.pid) > kill_gb:
            killed = f"killed by the benchmark's watchdog above {kill_gb:g} GB resident"
        elif not killed and time.perf_counter() - start > timeout_s:
            killed = f"killed by the benchmark's watchdog after {timeout_s:g} s"
        if killed:
            proc.kill()
        time.sleep(0.2)
    proc.returncode = status
    stderr = proc.stderr.read() if proc.stderr else ""
    peak = usage.ru_maxrss / 2**20  # KiB -> GiB
    try:
        row = json.loads(out.read_text())
    except (OSError, ValueError):
        tail = stderr.strip().splitlines()[-1] if stderr.strip() else f"exit status {status}"
        row = {"draft": path.name, "source": "sample" if path.parent.name == "wif_samples" else "real",
               "status": "killed" if killed else "error", "message": killed or tail,
               "total_s": time.perf_counter() - start}
    out.unlink(missing_ok=True)
    row["peak_gb"] = peak
    row["load_end"] = os.getloadavg()[0]
    return row


def time_cli(path: Path, rel_error: float, timeout_s: float, code: Path = REPO) -> float | None:
    """Wall seconds of ``weave-sim run`` on ``path`` (its whole output, pictures included) on the packages in
    ``code``; None if it failed."""
    import shutil

    folder = Path(tempfile.mkdtemp())
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(code), *filter(None, [os.environ.get("PYTHONPATH")])]))
    t0 = time.perf_counter()
    try:
        done = subprocess.run([sys.executable, "-m", "weave_sim.cli.main", "run", str(path.resolve()), "-o",
                               str(folder / "run"), "--rel-error", str(rel_error), "--no-progress"],
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, timeout=timeout_s, env=env)
    except subprocess.TimeoutExpired:
        return None
    finally:
        seconds = time.perf_counter() - t0
        shutil.rmtree(folder, ignore_errors=True)
    return seconds if done.returncode == 0 else None


def chart(rows: list[dict], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    several = len({r.get("code") for r in rows}) > 1  # a baseline beside this tree: say which row is which
    names = [r["draft"].removesuffix(".wif") + (f" ({r['code']})" if several else "") for r in rows]
    fig, (ax, am) = plt.subplots(1, 2, figsize=(13, 0.38 * len(rows) + 1.6), sharey=True,
                                 gridspec_kw={"width_ratios": [3, 1]})
    y = list(range(len(rows)))
    left = [0.0] * len(rows)
    colours = plt.get_cmap("tab10").colors
    for k, stage in enumerate(STAGES):
        w = [float(r.get(f"{stage}_s") or 0.0) for r in rows]
        ax.barh(y, w, left=left, color=colours[k], label=stage)
        left = [a + b for a, b in zip(left, w)]
    for i, r in enumerate(rows):
        if r.get("run_cli_s"):
            ax.scatter([float(r["run_cli_s"])], [i], marker="D", s=14, color="k", zorder=3,
                       label="weave-sim run (all outputs)" if i == min(
                           j for j, q in enumerate(rows) if q.get("run_cli_s")) else None)
        if r["status"] != "ok":
            ax.text(max(left[i], 0.5), i, f"  {r['status']}: {r.get('message', '')[:70]}", va="center", fontsize=7)
        else:
            ax.text(left[i], i, f" {left[i]:.0f} s, {r['triangles'] / 1e6:.2g} M tri", va="center", fontsize=7)
    for x, style in ((AIM_S, ":"), (GOAL_S, "--")):
        ax.axvline(x, color="k", ls=style, lw=0.8)
    ax.set_yticks(y, names, fontsize=8)
    ax.invert_yaxis()
    ax.set_xlabel("seconds (simulate_draft at --rel-error 0.03, fit --model auto, Klems export)")
    ax.legend(fontsize=7, ncol=4, loc="lower right")
    am.barh(y, [float(r.get("peak_gb") or 0.0) for r in rows], color="0.5", label="measured")
    am.scatter([float(r.get("estimated_peak_gb") or 0.0) for r in rows], y, marker="|", color="r", s=80,
               label="estimated (sim.budget)", zorder=3)
    am.axvline(GOAL_GB, color="k", ls="--", lw=0.8)
    am.set_xlabel("peak resident memory, GB")
    am.legend(fontsize=7, loc="lower right")
    loads = [r.get("load_start") for r in rows if r.get("load_start") is not None]
    fig.suptitle(f"weave-sim run on real drafts and samples (load average {min(loads):.1f}-{max(loads):.1f})"
                 if loads else "weave-sim run on real drafts and samples", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--rel-error", type=float, default=0.03)
    p.add_argument("--max-seconds", type=float, default=None, help="the sweep's time limit (library default)")
    p.add_argument("--only", nargs="*", default=(), help="substrings of draft names to run")
    p.add_argument("--kill-gb", type=float, default=12.0)
    p.add_argument("--timeout", type=float, default=1800.0, help="seconds before a child is killed")
    p.add_argument("--cli", action="store_true",
                   help="also time `weave-sim run` itself per draft (its pictures and tables included)")
    p.add_argument("--out", type=Path, default=REPO / "bench" / "results")
    p.add_argument("--baseline", metavar="REV", help="also run each draft on the code of this commit, just before")
    p.add_argument("--append", action="store_true", help="keep the CSV's earlier rows and add this run's")
    p.add_argument("--child", type=Path, help=argparse.SUPPRESS)
    p.add_argument("--json", type=Path, help=argparse.SUPPRESS)
    p.add_argument("--code", type=Path, default=REPO, help=argparse.SUPPRESS)
    args = p.parse_args(argv)
    if args.child:
        kw = {} if args.max_seconds is None else {"max_seconds": args.max_seconds}
        row = one(args.child, args.rel_error, kw.get("max_seconds", _library_default()), args.code)
        args.json.write_text(json.dumps(row))
        return 0

    sys.path.insert(0, str(REPO))
    from bench.results_io import earlier_rows, machine, stamp, write_rows

    codes = [("HEAD", REPO)]  # the tree's commit is read as each of its runs starts (work may land meanwhile)
    with tempfile.TemporaryDirectory() as scratch:
        if args.baseline:
            base = Path(scratch) / "baseline"
            base.mkdir()
            archive = subprocess.run(["git", "-C", str(REPO), "archive", args.baseline], capture_output=True, check=True)
            subprocess.run(["tar", "-x", "-C", str(base)], input=archive.stdout, check=True)
            codes.insert(0, (f"baseline {args.baseline}", base))
        rows = []
        for path in drafts(args.only):
            for label, code in codes:
                if code == REPO:
                    label = "HEAD " + subprocess.run(["git", "-C", str(REPO), "rev-parse", "--short", "HEAD"],
                                                     capture_output=True, text=True).stdout.strip()
                row = run_child(path, args.rel_error, args.max_seconds, args.kill_gb, args.timeout, code)
                row["code"] = label
                rows.append(row)
                if args.cli and row["status"] in ("ok", "incomplete"):
                    row["run_cli_s"] = time_cli(path, args.rel_error, args.timeout, code)
                _print_row(row)
    header = ["draft", "source", "status", "repeat", "triangles", "tolerance_mm", "thinnest_mm", "cover",
              "optical_depth", "total_s", *(f"{k}_s" for k in STAGES), "run_cli_s", "peak_gb", "estimated_peak_gb",
              "median_rel_error", "batches", "photons", "segments", "model", "fit_success", "load_start",
              "load_end", "message", "warnings", "code"]
    args.out.mkdir(parents=True, exist_ok=True)
    csv_path = args.out / "bench_real_drafts.csv"
    earlier = earlier_rows(csv_path, [*header, "machine", "date"]) if args.append else []
    date = stamp(["load"])["date"]  # one date for the whole run (the docs table shows the latest run's rows)
    write_rows(csv_path, [*header, "machine", "date"],
               [*earlier, *([r.get(k, "") for k in header] + [machine(), date] for r in rows)], float_format=".4g")
    chart(rows, args.out / "bench_real_drafts.png")
    ok = [r for r in rows if r["status"] == "ok"]
    print(f"wrote {args.out / 'bench_real_drafts.csv'} and .png: {len(ok)}/{len(rows)} finished; "
          f"{sum(r['total_s'] <= GOAL_S for r in ok)} within {GOAL_S:g} s, "
          f"{sum(r['peak_gb'] <= GOAL_GB for r in rows)} within {GOAL_GB:g} GB"
          + (f"; weave-sim run within {GOAL_S:g} s on {sum((r.get('run_cli_s') or 1e9) <= GOAL_S for r in ok)}"
             if args.cli else ""))
    return 0


def _print_row(row: dict) -> None:
    """One draft's line on stdout."""
    if row["status"] in ("ok", "incomplete"):
        parts = ", ".join(f"{k} {row[f'{k}_s']:.1f}" for k in STAGES)
        if row.get("run_cli_s"):
            parts += f"; weave-sim run {row['run_cli_s']:.1f} s"
        print(f"{row['draft']} ({row['code']}): {row['repeat']}, {row['triangles']} triangles, {row['total_s']:.1f} s "
              f"({parts}); peak {row['peak_gb']:.2f} GB (estimated {row['estimated_peak_gb']:.2f}); error "
              f"{row['median_rel_error']:.4f}; load {row['load_start']:.1f}", flush=True)
    else:
        print(f"{row['draft']} ({row['code']}): {row['status']}: {row.get('message', '')} (peak {row['peak_gb']:.2f} GB)",
              flush=True)


def _library_default():
    from sim.sweep import DEFAULT_MAX_SECONDS

    return DEFAULT_MAX_SECONDS


if __name__ == "__main__":
    sys.exit(main())
