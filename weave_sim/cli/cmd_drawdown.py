"""``weave-sim drawdown``: the weavers' draft picture (threading, tie-up, treadling, drawdown)."""

from __future__ import annotations

from pathlib import Path

from weave.atomic import check_writable
from weave.errors import InputError
from weave.wif import read_wif

FORMATS = (".png", ".pdf", ".svg")


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "drawdown",
        help="draw the draft: threading, tie-up, treadling (or liftplan) and the coloured drawdown",
        description="Draw a WIF draft as weavers read it: threading on top (end 1 at the right), tie-up at "
                    "the top right, treadling or liftplan at the right (pick 1 at the top), and the drawdown "
                    "in the threads' colours.",
        epilog="Example: weave-sim drawdown wif_samples/twill_2x2.wif -o out/twill_2x2_draft.png",
    )
    p.add_argument("wif", metavar="FABRIC.wif", help="the draft (WIF 1.1)")
    p.add_argument("-o", "--output", required=True, metavar="DRAFT.png", help="picture to write (.png, .pdf, .svg)")
    p.add_argument("--dpi", type=int, default=150, help="resolution of a PNG (default 150)")
    p.set_defaults(func=run)


def run(args) -> int:
    if Path(args.output).suffix.lower() not in FORMATS:
        raise InputError(f"output {args.output!r}: the suffix must be one of {', '.join(FORMATS)}")
    if args.dpi <= 0:
        raise InputError(f"--dpi {args.dpi}: must be positive")
    check_writable(args.output, section="-o")
    draft = read_wif(args.wif)
    from weave.drawdown_plot import render_drawdown

    render_drawdown(draft, args.output, dpi=args.dpi)
    print(f"wrote {args.output}")
    return 0
