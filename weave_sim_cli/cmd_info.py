"""``weave-sim info``: what a draft is (counts, repeat, weave class, yarns, cover, drawdown)."""

from __future__ import annotations

import json

import numpy as np

from weave.analysis import describe
from weave.wif import read_wif

#: Largest repeat side printed as a text drawdown.
TEXT_DRAWDOWN_MAX = 32


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "info",
        help="describe a draft: counts, repeat, weave class, yarns, cover, drawdown",
        description="Read a WIF draft and describe it. --json gives the full document, including the "
                    "drawdown (one string per pick from the first, one character per end from the first, "
                    "1 where the warp is on the face).",
        epilog="Example: weave-sim info wif_samples/twill_2x2.wif --json",
    )
    p.add_argument("wif", metavar="FABRIC.wif", help="the draft (WIF 1.1)")
    p.add_argument("--json", action="store_true", help="print the description as JSON")
    p.set_defaults(func=run)


def run(args) -> int:
    doc = describe(read_wif(args.wif))
    text = json.dumps(doc, indent=1) if args.json else format_text(doc)
    print(text)
    return 0


def _yarns(doc: dict, system: str) -> str:
    th, sp = doc["thickness_mm"][system], doc["spacing_mm"][system]

    def span(stats):
        if np.isclose(stats["min"], stats["max"]):
            return f"{stats['mean']:.3f} mm"
        return f"{stats['mean']:.3f} mm ({stats['min']:.3f}-{stats['max']:.3f})"

    colors = ", ".join(f"{c['rgb']} ×{c['threads']}" for c in doc["colors"][system][:4])
    more = len(doc["colors"][system]) - 4
    colors += f" and {more} more" if more > 0 else ""
    return (f"thickness {span(th)}, spacing {span(sp)} ({doc['threads_per_cm'][system]:.1f}/cm); "
            f"colours {colors}")


def text_drawdown(doc: dict) -> list:
    """The repeat as text, end 1 at the right and pick 1 at the top (as the drawdown picture):
    ``#`` where the warp is on the face, ``.`` where the weft is."""
    ends, picks = doc["repeat"]
    shown_e, shown_p = min(ends, TEXT_DRAWDOWN_MAX), min(picks, TEXT_DRAWDOWN_MAX)
    rows = [row[:shown_e][::-1].replace("1", "#").replace("0", ".") for row in doc["drawdown"][:shown_p]]
    cut = "" if (shown_e, shown_p) == (ends, picks) else f", first {shown_e} × {shown_p} shown"
    return [f"drawdown of the repeat (end 1 at right, pick 1 at top; # warp on face{cut}):"] + \
        [f"    {row}" for row in rows]


def format_text(doc: dict) -> str:
    """The human-readable description."""
    floats, cover = doc["floats"], doc["cover"]
    shed = "rising" if doc["rising_shed"] else "sinking"
    lines = [
        f"{doc['source']}: {doc['title'] or '(no title)'}",
        f"  size       {doc['ends']} ends × {doc['picks']} picks; repeat {doc['repeat'][0]} × {doc['repeat'][1]}",
        f"  loom       {doc['shafts']} shafts, {doc['treadles']} treadles, {shed} shed, lifts from {doc['lifts']}",
        f"  weave      {doc['weave']}",
        f"  warp       {_yarns(doc, 'warp')}",
        f"  weft       {_yarns(doc, 'weft')}",
        f"  floats     warp max {floats['warp']['max']} (mean {floats['warp']['mean']:.2f}), "
        f"weft max {floats['weft']['max']} (mean {floats['weft']['mean']:.2f}) threads",
        f"  cover      warp {cover['warp']:.3f}, weft {cover['weft']:.3f}, total {cover['total']:.3f}; "
        f"open {100 * doc['openness']:.1f} % at normal incidence",
    ]
    return "\n".join(lines + text_drawdown(doc))
