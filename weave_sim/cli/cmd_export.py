"""``weave-sim export``: fitted parameters as tables (CSV, JSON, Markdown, LaTeX) or renderer inputs."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from weave.errors import InputError

EPILOG = """examples:
  weave-sim export plain.params.json twill.params.json --format md
  weave-sim export plain.params.json --format latex -o table.tex
  weave-sim export plain.T.json plain.R.json --format klems -o plain.xml
  weave-sim export plain.T.json plain.R.json --format klems -o plain.xml --solar plain.solar.T.json plain.solar.R.json
  weave-sim export plain.T.json plain.R.json --format mitsuba -o plain_bsdf.xml"""


def register(subparsers) -> None:
    from fit.export import FORMATS

    p = subparsers.add_parser("export", help="parameter tables and renderer inputs from PARAMS.json files",
                              description="One row per fabric and model, values with standard errors; or a "
                                          "renderer input: a Mitsuba 3 XML fragment, or an LBNL BSDF XML "
                                          "in WINDOW's layout (Klems full basis, patch-averaged, visible and "
                                          "solar bands, T and R, front and back, the ballistic part on the "
                                          "diagonal) for WINDOW/pywincalc, Radiance and EnergyPlus.",
                              epilog=EPILOG, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("params", nargs="+", metavar="PARAMS.json", help="fits written by weave-sim fit")
    p.add_argument("--format", required=True, choices=FORMATS, help="output format")
    p.add_argument("-o", "--output", help="file to write (default: standard output; required for klems)")
    p.add_argument("--reflection-back", metavar="PARAMS.json",
                   help="klems only: a reflection fit of the back face (default: the front's for both faces)")
    p.add_argument("--solar", nargs="+", metavar="PARAMS.json",
                   help="klems only: T (and R) fits of a solar-band simulation (default: the solar band is the "
                        "visible one, as the simulation is grey)")
    p.add_argument("--fabric", metavar="FABRIC.wif",
                   help="klems only: the draft of the sweep (default: the one its sidecar names), for the "
                        "ballistic part, thickness and title")
    p.add_argument("--name", help="klems only: the Material name (default: the draft's title)")
    p.add_argument("--manufacturer", default="weave-sim", help="klems only: the Material manufacturer")
    p.set_defaults(func=run)


def run(args) -> int:
    from fit.export import export_klems, export_text, klems_source, load_records
    from weave.atomic import check_writable, write_text

    for path in [*args.params, *([args.reflection_back] if args.reflection_back else []), *(args.solar or []),
                 *([args.fabric] if args.fabric else [])]:
        if not Path(path).is_file():
            raise InputError("no such file", file=path)
    for option in ("reflection_back", "solar", "fabric", "name"):
        if getattr(args, option) and args.format != "klems":
            flag = "--" + option.replace("_", "-")
            raise InputError(f"{flag} applies to --format klems only", section=flag)
    if args.format == "klems" and not args.output:
        raise InputError("klems export needs -o OUT.xml", section="--output")
    if args.output:
        check_writable(args.output, section="-o")
    records = load_records(args.params)
    if args.format == "klems":
        back = load_records([args.reflection_back])[0] if args.reflection_back else None
        solar = load_records(args.solar) if args.solar else None
        from weave_sim.twin.klems_fabric import fabric_for_export

        facts = fabric_for_export(*klems_source(records), wif=args.fabric)
        bsdf, facts = export_klems(records, args.output, reflection_back=back, solar=solar, facts=facts,
                                   name=args.name, manufacturer=args.manufacturer)
        report_klems(bsdf, facts, args.output)
        return 0
    text = export_text(records, args.format)
    if args.output:
        write_text(args.output, text)
        print(f"{len(records)} rows ({args.format}) -> {args.output}")
    else:
        sys.stdout.write(text)
    return 0


def report_klems(bsdf, facts, output) -> None:
    """Print what a Klems file written to ``output`` holds (its blocks and openness) and, on stderr, what it
    lacks (:attr:`fit.klems_fabric.ExportFabric.warnings`, a missing reflection fit)."""
    for warning in facts.warnings:
        print(f"weave-sim: warning: {warning}", file=sys.stderr)
    if not any(side == "R" for side, _, _ in bsdf.blocks):
        print("weave-sim: warning: no reflection fit given: the file holds transmission only "
              "(Radiance reads it; pywincalc, WINDOW and EnergyPlus need reflection too: fit --side R and "
              "pass it)", file=sys.stderr)
    blocks = ", ".join(f"{s} {f}" for s, f, band in bsdf.blocks if band == "visible")
    openness = f", openness {facts.openness:.4f}" if facts.openness is not None else ""
    print(f"{len(bsdf.blocks)} Klems blocks (visible and solar: {blocks}{openness}) -> {output}")
