"""Quick start: a weaving draft to a fitted BSSTDF table, in one Python process.

Runs what ``weave-sim run`` runs, through the library: the draft's OGM-3 sweep simulated
(:func:`sim.simulate_draft`), written as CSV + sidecar JSON + EXR, the macroscopic model chosen
and fitted (:func:`fit.fit_sweep`), PARAMS.json written, and its Markdown table printed.

Usage::

    .venv/bin/python docs/examples/quickstart.py [OUT_DIR] [REL_ERROR]

(default ``out/quickstart`` and 0.05: a sweep with 5 % median relative standard error).
"""

import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]


def main(out_dir="out/quickstart", rel_error=0.05) -> str:
    """Run the example; return the Markdown table it prints."""
    # --- the README's "Python API" section shows the lines below, from here ...
    import fit
    import sim
    from fit.export import export_text, load_records

    out = Path(out_dir)
    sweep = sim.simulate_draft(REPO / "wif_samples" / "plain.wif", rel_error=rel_error, seed=0)
    files = sweep.write(out / "plain.csv")  # plain.csv, plain.json (sidecar), plain.exr
    print(f"sweep: {len(sweep)} rows, median rel. error {sweep.median_rel_error:.3f}, "
          f"T_b at 40° elevation {sweep.t_ballistic[0]:.3f}")

    result = fit.fit_sweep(files["csv"], model="auto")  # or fit.fit_sweep(sweep): no file needed
    print(f"fit: {result.name} ({result.status}), log10 RMS {result.metrics['log10_rms']:.3f}")
    result.write(out / "plain.params.json")

    table = export_text(load_records([out / "plain.params.json"]), "md")
    print(table)
    # --- ... to here.
    return table


if __name__ == "__main__":
    sys.path.insert(0, str(REPO))
    args = sys.argv[1:]
    main(*(args[:1] or ["out/quickstart"]), *(float(a) for a in args[1:2]))
