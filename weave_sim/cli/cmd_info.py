"""``weave-sim info``: what a draft is (counts, repeat, weave class, yarns, cover, optics, drawdown), or what a
Klems BSDF file holds (its blocks, each angle-resolved or a uniform model: :mod:`fit.klems_content`).

It also says what the file leaves unsaid and weave-sim assumes (thickness = spacing, default
optics: :mod:`weave.defaults`) and what that implies (cover, optical depth): the ``optics``,
``defaults`` and ``note`` lines, and ``optics`` / ``defaults`` in ``--json``.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from weave.defaults import LABELS, info_document
from weave.errors import InputError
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
        epilog="Examples:\n  weave-sim info wif_samples/twill_2x2.wif --json\n  weave-sim info measured_fabric.xml",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("wif", metavar="FABRIC.wif", help="the draft (WIF 1.1), or an LBNL Klems BSDF .xml file")
    p.add_argument("--json", action="store_true", help="print the description as JSON")
    p.set_defaults(func=run)


def run(args) -> int:
    if Path(args.wif).suffix.lower() == ".xml":
        from fit.klems_content import describe, format_description

        doc = describe(args.wif)
        print(json.dumps(doc, indent=1) if args.json else format_description(doc))
        return 0
    doc = info_document(read_wif(args.wif))
    text = json.dumps(doc, indent=1) if args.json else format_text(doc)
    print(text)
    return 0


def optics_lines(doc: dict) -> list:
    """The ``optics``, ``defaults`` and ``note`` lines of the text description."""
    optics, defaults = doc.get("optics"), doc.get("defaults")
    if not optics or not defaults:
        return []

    def values(o):
        return f"σ_t {o['sigma_t_per_mm']:g}/mm, albedo {o['albedo']:g}, g {o['g']:g}"

    used = (f"{values(optics['warp'])} for both systems" if optics["warp"] == optics["weft"]
            else f"warp {values(optics['warp'])}; weft {values(optics['weft'])}")
    defaulted = defaults["optics"]  # system -> {field: value} of the fields the file did not give
    if not defaulted:
        origin = "from the file"
    elif all(len(defaulted.get(s, ())) == 3 for s in ("warp", "weft")):
        origin = "defaults: not in the file"
    else:
        origin = "defaults for " + "; ".join(f"{s} {', '.join(LABELS[f] for f in defaulted[s])}"
                                             for s in ("warp", "weft") if s in defaulted)
    depth = defaults["optical_depth"]
    lines = [f"  optics     {used} ({origin}); optical depth σ_t × thickness {depth['warp']:.3g} warp, "
             f"{depth['weft']:.3g} weft"]
    fuzz = doc.get("fuzz")
    if fuzz:
        lines.append(f"  fuzz       σ_t {fuzz['sigma_t_per_mm']:g}/mm between the yarns and {fuzz['height_mm']:g} mm "
                     f"beyond them on each face, albedo {fuzz['albedo']:g}, g {fuzz['g']:g}")
    coating = doc.get("coating")
    if coating:
        lines.append(f"  coating    a thin film of index {coating['index']:g} over the yarns (reflects light off "
                     f"their surfaces into a gloss lobe of g {coating['gloss']:g})")
    surface = doc.get("surface")
    if surface:
        lines.append(f"  surface    yarns of index {surface['index']:g} behind a rough dielectric surface (GGX α "
                     f"{surface['roughness']:g}: reflects and refracts the light crossing it)")
    if defaults["lengths"]:
        parts = [f"{key} {d['value']} ({d['threads']} of {d['of']} threads)" for key, d in defaults["lengths"].items()]
        lines.append(f"  defaults   {', '.join(parts)}: not in the file")
    prefix = f"{doc['source']}: " if doc.get("source") else ""
    lines += [f"  note       {m[len(prefix):] if prefix and m.startswith(prefix) else m}" for m in defaults["warnings"]]
    if defaults.get("settings_error"):
        lines.append(f"  note       bad [PRIVATE WEAVE-SIM] section: {defaults['settings_error']}")
    return lines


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
    return "\n".join(lines + region_lines(doc) + optics_lines(doc) + text_drawdown(doc))


def region_lines(doc: dict) -> list:
    """The ``region`` lines of a draft with several weave regions, each with its repeat, share and first blocks
    (1-based thread numbers), and the option that simulates them one by one; none for one weave."""
    regions = doc.get("regions") or []
    if len(regions) <= 1:
        return []
    lines = []
    for r in regions:
        blocks = "; ".join(f"ends {e0 + 1}-{e1}, picks {p0 + 1}-{p1}" for e0, e1, p0, p1 in r["blocks"][:3])
        more = f" and {len(r['blocks']) - 3} more blocks" if len(r["blocks"]) > 3 else ""
        lines.append(f"  region     {r['name']}: {r['weave']}, repeat {r['repeat'][0]} × {r['repeat'][1]}, "
                     f"{100 * r['fraction']:.0f} % of the cloth ({blocks}{more})")
    names = "|".join(r["name"] for r in regions)
    lines.append(f"  simulate   each region on its own repeat: --region {names}|all (run, simulate, catalogue)")
    return lines
