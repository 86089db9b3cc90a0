"""Entry point of ``weave-sim``: parse once, dispatch, map errors to exit codes in one place.

Exit status (docs/formats.md): 0 success, 2 bad input (one line naming file and line or
section, no traceback), 1 any other failure. ``--debug`` shows tracebacks.

Each subcommand lives in ``weave_sim.cli/cmd_<name>.py`` and provides
``register(subparsers)``, which adds its parser and sets ``func`` to a callable
``func(args) -> int``. Warnings raised while a command runs are printed here, one line
each (``weave-sim: warning: ...``), for every command alike.
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys
import traceback

from weave.errors import InputError
from weave_sim.cli.messages import warnings_on_stderr

COMMANDS = ("info", "drawdown", "geometry", "simulate", "slab", "fit", "compare", "export", "calibrate", "render",
            "run", "catalogue")


def build_parser(only: str | None = None) -> argparse.ArgumentParser:
    """The full parser, or with ``only`` just that subcommand (so a run imports one command's code)."""
    parser = argparse.ArgumentParser(
        prog="weave-sim",
        description="Derive how woven cloth transmits light from its weaving draft (WIF).",
        epilog="Example: weave-sim run wif_samples/plain.wif -o out/plain",
    )
    parser.add_argument("--debug", action="store_true", help="show tracebacks on errors")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for name in (only,) if only in COMMANDS else COMMANDS:
        try:
            module = importlib.import_module(f"weave_sim.cli.cmd_{name}")
        except ModuleNotFoundError as exc:  # subcommand not built yet
            if exc.name != f"weave_sim.cli.cmd_{name}":
                raise
            continue
        module.register(sub)
    return parser



def main(argv=None) -> int:
    """Run the command line; return the exit status instead of exiting."""
    argv = sys.argv[1:] if argv is None else list(argv)
    command = next((a for a in argv if not a.startswith("-")), None)
    parser = build_parser(command)
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # argparse: --help (0) or a usage error (2)
        return int(exc.code or 0)
    try:
        with warnings_on_stderr():
            return int(args.func(args) or 0)
    except InputError as exc:
        if args.debug:
            traceback.print_exc()
        print(f"weave-sim: error: {exc}", file=sys.stderr)
        return 2
    except BrokenPipeError:  # e.g. `weave-sim info x.wif | head`: the reader left, nothing to report
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 1
    except KeyboardInterrupt:
        print("weave-sim: interrupted", file=sys.stderr)
        return 1
    except Exception as exc:  # noqa: BLE001 - the one place that maps failures to status 1
        if args.debug:
            traceback.print_exc()
        print(f"weave-sim: internal error: {type(exc).__name__}: {exc} (rerun with --debug for details)",
              file=sys.stderr)
        return 1


def entry() -> None:
    """Console-script entry point."""
    sys.exit(main())


if __name__ == "__main__":
    entry()
