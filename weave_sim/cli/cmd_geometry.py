"""``weave-sim geometry``: the periodic yarn tile of a draft's minimal repeat, as a PLY mesh."""

from __future__ import annotations

import math
from pathlib import Path

from sim.budget import check_draft, tile_limits
from weave.atomic import check_writable
from weave.errors import InputError
from weave.geometry import build_tile_report, draft_tile_inputs, save_ply
from weave.wif import read_wif


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "geometry",
        help="build the periodic yarn tile of a draft and write it as a PLY mesh",
        description="Build the yarn-level geometry of the draft's minimal repeat: crimped, flattened "
                    "yarns (uneven where the draft's [PRIVATE WEAVE-SIM] section says so), one closed "
                    "mesh per yarn, exactly periodic in x and y, warp and weft never overlapping. "
                    "Prints triangle counts, the tolerance reached, the period and the thickness.",
        epilog="Example: weave-sim geometry wif_samples/plain.wif -o out/plain_tile.ply --preview out/plain_tile.png",
    )
    p.add_argument("wif", metavar="FABRIC.wif", help="the draft (WIF 1.1)")
    p.add_argument("-o", "--output", metavar="TILE.ply", required=True, help="where to write the mesh (PLY)")
    p.add_argument("--preview", metavar="TILE.png", help="also write a picture of the tile")
    p.add_argument("--tolerance", metavar="MM", type=float,
                   help="largest distance between mesh and ideal yarn surface, mm (default 2%% of the "
                        "thinnest yarn)")
    p.add_argument("--no-crimp", action="store_true", help="straight yarns: warp above weft, no interlacing")
    p.add_argument("--no-flatten", action="store_true", help="round sections instead of flattened ones")
    p.add_argument("--warp-cv", type=float, metavar="CV", help="override the warp's radius variation (CV)")
    p.add_argument("--weft-cv", type=float, metavar="CV", help="override the weft's radius variation (CV)")
    p.add_argument("--seed", type=int, help="override the seed of the unevenness")
    p.add_argument("--max-memory-gb", type=float, default=4.0, metavar="GB",
                   help="memory budget of the tile (default 4): estimated before it is built; a default tolerance "
                        "is coarsened to fit, a draft that cannot fit is refused")
    p.set_defaults(func=run)


def run(args) -> int:
    if args.tolerance is not None and not (math.isfinite(args.tolerance) and args.tolerance > 0):
        raise InputError(f"--tolerance must be a positive length in mm, got {args.tolerance}")
    if Path(args.output).suffix.lower() != ".ply":
        raise InputError(f"{args.output}: the tile is written as PLY; name the file *.ply", section="-o")
    check_writable(args.output, section="-o")
    if args.preview:
        check_writable(args.preview, section="--preview")
    overrides = {"crimp": not args.no_crimp, "flatten": not args.no_flatten, "tolerance_mm": args.tolerance}
    for key in ("warp_cv", "weft_cv", "seed"):
        if getattr(args, key) is not None:
            overrides[key] = getattr(args, key)
    draft = read_wif(args.wif)
    check_draft(draft, args.max_memory_gb, **overrides)
    repeat, options = draft_tile_inputs(draft, **overrides, **tile_limits(args.max_memory_gb))
    tile, report = build_tile_report(*repeat, options)
    save_ply(tile, args.output)
    print("\n".join(report_lines(tile, report)))
    print(f"wrote {args.output}")
    if args.preview:
        from weave.preview import render_tile

        ends, picks = tile.interlacement.shape[1], tile.interlacement.shape[0]
        render_tile(tile, args.preview, warp_colors=draft.warp_colors[:ends], weft_colors=draft.weft_colors[:picks])
        print(f"wrote {args.preview}")
    return 0


def report_lines(tile, report) -> list:
    """What ``geometry`` prints of a tile: its size and thickness, triangles, the tolerance reached and the
    warp-weft separation (:class:`weave.geometry.GeometryReport`)."""
    ends, picks = tile.interlacement.shape[1], tile.interlacement.shape[0]
    return [f"tile: {ends} ends × {picks} picks, period {tile.period[0]:.4g} × {tile.period[1]:.4g} mm, "
            f"thickness {tile.z_range[1] - tile.z_range[0]:.4g} mm (z {tile.z_range[0]:.4g} to {tile.z_range[1]:.4g})",
            f"triangles: {tile.triangle_count} (warp {report.triangles['warp']}, weft {report.triangles['weft']}; "
            f"{report.segments_around['warp']}/{report.segments_around['weft']} around each section)",
            f"tolerance: {report.tolerance_reached_mm:.4g} mm reached (asked {report.tolerance_mm:.4g} mm); "
            f"warp-weft separation {report.separation_mm:.4g} mm, no overlap"]
