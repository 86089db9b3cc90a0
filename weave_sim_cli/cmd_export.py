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
  weave-sim export plain.T.json plain.R.json --format mitsuba -o plain_bsdf.xml"""


def register(subparsers) -> None:
    from fit.export import FORMATS

    p = subparsers.add_parser("export", help="parameter tables and renderer inputs from PARAMS.json files",
                              description="One row per fabric and model, values with standard errors; or a "
                                          "renderer input: a Mitsuba 3 XML fragment, or an LBNL BSDF XML "
                                          "(Klems full basis, patch-averaged, T and R, front and back) for "
                                          "Radiance, WINDOW and EnergyPlus.",
                              epilog=EPILOG, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("params", nargs="+", metavar="PARAMS.json", help="fits written by weave-sim fit")
    p.add_argument("--format", required=True, choices=FORMATS, help="output format")
    p.add_argument("-o", "--output", help="file to write (default: standard output; required for klems)")
    p.add_argument("--reflection-back", metavar="PARAMS.json",
                   help="klems only: a reflection fit of the back face (default: the front's for both faces)")
    p.set_defaults(func=run)


def run(args) -> int:
    from fit.export import export_klems, export_text, load_records
    from weave.atomic import write_text

    for path in [*args.params, *([args.reflection_back] if args.reflection_back else [])]:
        if not Path(path).is_file():
            raise InputError("no such file", file=path)
    if args.reflection_back and args.format != "klems":
        raise InputError("--reflection-back applies to --format klems only", section="--reflection-back")
    records = load_records(args.params)
    if args.format == "klems":
        if not args.output:
            raise InputError("klems export needs -o OUT.xml", section="--output")
        back = load_records([args.reflection_back])[0] if args.reflection_back else None
        matrices = export_klems(records, args.output, reflection_back=back)
        if not any(side == "R" for side, _ in matrices):
            print("weave-sim: warning: no reflection fit given: the file holds transmission only "
                  "(WINDOW and EnergyPlus want reflection too; fit --side R and pass it)", file=sys.stderr)
        print(f"{len(matrices)} Klems blocks ({', '.join(f'{s} {f}' for s, f in matrices)}) -> {args.output}")
        return 0
    text = export_text(records, args.format)
    if args.output:
        write_text(args.output, text)
        print(f"{len(records)} rows ({args.format}) -> {args.output}")
    else:
        sys.stdout.write(text)
    return 0
