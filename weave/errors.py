"""The project's error type for bad input.

Every problem with user input (a WIF file, a sweep CSV, a command-line value) is
raised as :class:`InputError`. The command line prints ``str(err)`` as one line
and exits with status 2; anything else is a bug (status 1).
"""

from __future__ import annotations


class InputError(ValueError):
    """Bad input, located as precisely as is known.

    Parameters
    ----------
    message : str
        What is wrong and, where it helps, what would be right.
    file : str, optional
        The file the input came from.
    section : str, optional
        The section (e.g. a WIF ``[TIEUP]``) or column the problem is in.
    line : int, optional
        1-based line number in ``file``.
    """

    def __init__(self, message: str, *, file: str | None = None,
                 section: str | None = None, line: int | None = None):
        self.message = message
        self.file = file
        self.section = section
        self.line = line
        super().__init__(str(self))

    def __str__(self) -> str:
        where = []
        if self.file:
            where.append(str(self.file))
        if self.line is not None:
            where.append(f"line {self.line}")
        if self.section:
            where.append(f"[{self.section}]")
        prefix = ": ".join([" ".join(where)]) if where else ""
        return f"{prefix}: {self.message}" if prefix else self.message
