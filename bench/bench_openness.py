"""How the openness falls with incidence: the measured straight-through T_b against the calibrated twins'.

For each measured file of :data:`bench_calibrate.PAIRS` and its calibrated twin
(``bench/results/calibrate_<name>.wif``, written by ``bench/bench_calibrate.py``): the measured T_b
per light (:meth:`weave_sim.twin.measurement.Measurement.straight_through`: the straight-through patch less the
scattered floor) and the twin's (:meth:`weave_sim.twin.objective.Simulator.ballistic`, with its calibrated
optics, and with opaque yarns: the gaps alone, through the twin's fuzz if it has any), against
incidence, each azimuth a point, and at the largest incidence against azimuth. What it shows:
whether the twin's gaps close with incidence as fast as the fabric's and where the training
incidences (<= 30°) leave that shape open. Writes
``bench/results/bench_openness.csv`` and ``bench_openness.png``.

Usage::

    .venv/bin/python bench/bench_openness.py [--results bench/results]
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "bench"))
from bench_calibrate import DATA, PAIRS  # noqa: E402


def openness(measured: Path, twin_wif: Path, incidence_max_deg: float = 50.0) -> dict:
    """Measured and twin T_b per light of ``measured`` up to ``incidence_max_deg``: columns of arrays."""
    from weave_sim.twin.calibrate import CalibrationSettings
    from weave_sim.twin.objective import Simulator
    from weave_sim.twin.parameters import PARAMETERS, draft_values
    from weave_sim.twin.measurement import load_measurement
    from weave.wif import read_wif

    m = load_measurement(measured, incidence_max_deg)
    draft = read_wif(twin_wif)
    simulator = Simulator(draft, m, CalibrationSettings())
    values = draft_values(draft)
    lights = np.arange(len(m.lights))
    return {"incidence_deg": m.incidence_deg,
            "azimuth_deg": np.degrees(np.arctan2(m.lights[:, 1], m.lights[:, 0])) % 360.0,
            "measured": m.straight_through(),
            "twin": simulator.ballistic(values, lights),
            "twin_gaps": simulator.ballistic({**values, "sigma_t": PARAMETERS["sigma_t"].upper}, lights)}


def plot(tables: dict, path: Path) -> None:
    import matplotlib

    from weave_sim.twin.calibrate import CalibrationSettings

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    train_max_deg = CalibrationSettings().train_max_deg  # bench_calibrate's, the default
    fig, axes = plt.subplots(2, len(tables), figsize=(5.2 * len(tables), 7.6), squeeze=False)
    for col, (name, t) in enumerate(tables.items()):
        ax = axes[0, col]
        normal = t["incidence_deg"] < 1e-6
        scale = float(t["measured"][normal][0])
        for key, style, label in (("measured", "ko", "measured"), ("twin", "r^", "twin"),
                                  ("twin_gaps", "bs", "twin, opaque yarns (its gaps and fuzz)")):
            ax.plot(t["incidence_deg"] + (0 if key == "measured" else 0.8 if key == "twin" else -0.8),
                    t[key] / scale, style, ms=3.5, alpha=0.6, label=label)
        ax.axvspan(-2, train_max_deg + 1, color="0.92", zorder=0, label="training incidences")
        ax.set(xlabel="incidence, degrees", ylabel="T_b / measured T_b at normal incidence", title=name)
        ax.legend(fontsize=8)
        ax = axes[1, col]
        top = t["incidence_deg"] > t["incidence_deg"].max() - 1e-6
        order = np.argsort(t["azimuth_deg"][top])
        for key, style in (("measured", "ko-"), ("twin", "r^-"), ("twin_gaps", "bs--")):
            ax.plot(t["azimuth_deg"][top][order], t[key][top][order], style, ms=3.5, label=key)
        ax.set(xlabel="light azimuth, degrees (0: across the warp)", ylabel="T_b",
               title=f"{name} at {t['incidence_deg'].max():.0f}° incidence", xticks=range(0, 361, 45))
        ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv=None) -> int:
    sys.path.insert(0, str(REPO))
    from results_io import write_rows

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--results", type=Path, default=REPO / "bench" / "results",
                        help="folder with calibrate_<name>.wif (bench_calibrate.py's output); written to as well")
    args = parser.parse_args(argv)
    load = os.getloadavg()[0]
    tables, rows = {}, []
    for name, (measured, _) in PAIRS.items():
        t = openness(DATA / measured, args.results / f"calibrate_{name}.wif")
        tables[name] = t
        rows += [[name, *(float(t[k][i]) for k in t)] for i in range(len(t["measured"]))]
        for inc in np.unique(np.round(t["incidence_deg"])):
            ring = np.isclose(np.round(t["incidence_deg"]), inc)
            print(f"{name} {inc:4.0f}°: measured T_b {np.mean(t['measured'][ring]):.4f} "
                  f"[{np.min(t['measured'][ring]):.4f}, {np.max(t['measured'][ring]):.4f}], twin "
                  f"{np.mean(t['twin'][ring]):.4f} [{np.min(t['twin'][ring]):.4f}, {np.max(t['twin'][ring]):.4f}], "
                  f"gaps alone {np.mean(t['twin_gaps'][ring]):.4f}")
    write_rows(args.results / "bench_openness.csv", ["pair", *tables[next(iter(tables))]], rows)
    plot(tables, args.results / "bench_openness.png")
    print(f"wrote {args.results / 'bench_openness.csv'} and bench_openness.png; load {load:.1f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
