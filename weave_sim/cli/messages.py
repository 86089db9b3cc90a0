"""How the command line shows warnings: one line each on stderr, ``weave-sim: warning: ...``."""

from __future__ import annotations

import contextlib
import sys
import warnings


@contextlib.contextmanager
def warnings_on_stderr(prog: str = "weave-sim"):
    """Within the block, print each warning as one line (no source line, no Python location)."""

    def show(message, category, filename, lineno, file=None, line=None):
        print(f"{prog}: warning: {message}", file=sys.stderr)

    with warnings.catch_warnings():
        warnings.simplefilter("default")
        warnings.showwarning = show
        yield
