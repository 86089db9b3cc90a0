"""``weave-sim slab``: the Monte Carlo tracer on a homogeneous slab (the validation case)."""

from __future__ import annotations

import argparse
import json


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "slab",
        help="trace a homogeneous, index-matched slab (no yarn structure): R, T, A",
        description="Run the yarn tracer on a homogeneous slab 1 mm thick, wrapped laterally, "
                    "index-matched (n = 1). T includes the ballistic (unscattered) part.",
        epilog="Example:\n  weave-sim slab --optical-depth 2 --albedo 0.9 --g 0.5 --incidence 60 --json",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("--optical-depth", type=float, required=True, metavar="TAU", help="normal optical depth (>= 0)")
    p.add_argument("--albedo", type=float, required=True, help="single-scattering albedo in [0, 1]")
    p.add_argument("--g", type=float, required=True, help="Henyey-Greenstein asymmetry in (-1, 1)")
    p.add_argument("--incidence", type=float, default=0.0, metavar="DEG",
                   help="polar angle of incidence from the normal, degrees (default 0)")
    p.add_argument("--photons", type=int, default=100_000, metavar="N", help="photons to trace (default 100000)")
    p.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    p.add_argument("--variant", default=None, help="Mitsuba variant (default llvm_ad_mono or $WEAVE_SIM_VARIANT)")
    p.add_argument("--json", action="store_true", help="print the result as JSON")
    p.set_defaults(func=run)


def run(args) -> int:
    from sim.slab import run_slab

    res = run_slab(args.optical_depth, args.albedo, args.g, args.incidence, photons=args.photons,
                   seed=args.seed, variant=args.variant)
    if args.json:
        print(json.dumps(res, indent=2))
    else:
        print(f"R = {res['R']:.5f} ± {res['R_stderr']:.5f}   T = {res['T']:.5f} ± {res['T_stderr']:.5f} "
              f"(ballistic {res['T_b']:.5f})   A = {res['A']:.5f} ± {res['A_stderr']:.5f}   "
              f"[{res['photons']} photons, {res['seconds']:.2f} s]")
    return 0
