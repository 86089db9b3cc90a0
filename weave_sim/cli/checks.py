"""Option checks shared by several subcommands (one message wording for all of them)."""

from __future__ import annotations

from weave.errors import InputError


def check_fit_options(args) -> None:
    """``--starts`` (>= 1) and ``--incidence-max`` (in [0, 90] degrees, or absent) of ``fit`` and ``compare``."""
    if args.starts < 1:
        raise InputError(f"--starts must be at least 1, got {args.starts}", section="--starts")
    if args.incidence_max is not None and not 0 <= args.incidence_max <= 90:
        raise InputError(f"--incidence-max must lie in [0, 90] degrees, got {args.incidence_max}",
                         section="--incidence-max")


def parse_resolution(text: str) -> tuple[int, int]:
    """``--resolution WxH`` of ``render`` and ``catalogue`` as (width, height) pixels."""
    try:
        width, height = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise InputError(f"--resolution must read WIDTHxHEIGHT (e.g. 640x480), not {text!r}",
                         section="--resolution") from None
    return width, height
