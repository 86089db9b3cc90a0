"""``weave-sim slab``: the Monte Carlo tracer on a homogeneous slab (the validation case)."""

from __future__ import annotations

import argparse
import json


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "slab",
        help="trace a homogeneous, index-matched slab (no yarn structure): R, T, A",
        description="Run the yarn tracer on a homogeneous slab, wrapped laterally, index-matched (n = 1): "
                    "1 mm thick up to optical depth 1, beyond that as thick as the optical depth needs "
                    "with σ_t near 1/mm (so any finite depth, 1e9 included, stays exact in float32). "
                    "T includes the ballistic (unscattered) part; 'truncated' is the weight of walks cut "
                    "at the collision bound (booked in A).",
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
    p.add_argument("--max-collisions", type=int, default=None, metavar="N",
                   help="bound on collisions per photon (default 20000); the weight cut there is reported as "
                        "'truncated': a warning above 1e-4, an error above 1e-2")
    p.add_argument("--variant", default=None, help="Mitsuba variant (default llvm_ad_mono or $WEAVE_SIM_VARIANT)")
    p.add_argument("--json", action="store_true", help="print the result as JSON")
    p.set_defaults(func=run)


def run(args) -> int:
    from sim.slab import run_slab
    from sim.tracer import MAX_COLLISIONS

    max_collisions = MAX_COLLISIONS if args.max_collisions is None else args.max_collisions
    res = run_slab(args.optical_depth, args.albedo, args.g, args.incidence, photons=args.photons,
                   seed=args.seed, variant=args.variant, max_collisions=max_collisions)
    if args.json:
        print(json.dumps(res, indent=2))
    else:
        print(f"R = {res['R']:.5f} ± {res['R_stderr']:.5f}   T = {res['T']:.5f} ± {res['T_stderr']:.5f} "
              f"(ballistic {res['T_b']:.5f})   A = {res['A']:.5f} ± {res['A_stderr']:.5f}   "
              f"truncated {res['truncated']:.2g}   [{res['photons']} photons, {res['seconds']:.2f} s]")
    return 0
