"""Whole-or-nothing file output: write to a temporary name beside the target, then rename.

Where the output cannot go (a missing folder that cannot be created, a read-only or
special file system such as ``/proc``, a name that is a folder) the writer raises
:class:`~weave.errors.InputError` naming the file, not a bare :class:`OSError`: the
command line turns it into one line and exit status 2. :func:`check_writable` probes a
target the same way before any work is done (``os.access`` is not enough: it says yes
to root where writing still fails).
"""

from __future__ import annotations

import contextlib
import os
import shutil
import tempfile
from pathlib import Path

from weave.errors import InputError


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


@contextlib.contextmanager
def atomic_path(path):
    """Yield a temporary path in the target's folder; rename it onto ``path`` on success.

    On any exception the temporary file is removed and ``path`` is left untouched.
    Use it for writers that want a file name (trimesh, matplotlib, OpenEXR).
    """
    path = Path(path)
    if path.is_dir():
        raise InputError("is a directory, not a file", file=str(path))
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=path.suffix + ".part", dir=path.parent)
    except OSError as exc:
        raise _unwritable(path, exc) from None
    os.close(fd)
    try:
        yield Path(tmp)
        os.chmod(tmp, 0o666 & ~_umask())  # mkstemp makes 0600; give the file the usual mode
        try:
            os.replace(tmp, path)
        except OSError as exc:
            raise _unwritable(path, exc) from None
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise


def _unwritable(path: Path, exc: OSError) -> InputError:
    """The one-line error of an output that cannot be written."""
    return InputError(f"cannot write into {path.parent} ({exc.strerror or type(exc).__name__}); "
                      "choose a writable folder", file=str(path))


def check_writable(path, *, folder: bool = False, section: str | None = None) -> Path:
    """Make sure ``path`` can be written, before the work that produces it.

    Probes by doing: a temporary file is created and removed in the target's folder; a
    folder that does not exist yet is checked by creating (and removing) a temporary
    folder in its nearest existing ancestor. Nothing is left behind.

    Parameters
    ----------
    path : str or Path
        The file to be written (or, with ``folder``, the folder to be written into).
    folder : bool
        ``path`` is an output folder (``run -o DIR``, ``compare -o DIR``).
    section : str, optional
        The option that named it (``"-o"``), for the message.

    Returns
    -------
    Path

    Raises
    ------
    InputError
        The path is a folder where a file is wanted (or a file where a folder is), or
        its folder cannot be created or written.
    """
    path = Path(path)
    target = path if folder else path.parent
    if not folder and path.is_dir():
        raise InputError("is a directory, not a file", file=str(path), section=section)
    if folder and path.exists() and not path.is_dir():
        raise InputError("is a file, not a directory", file=str(path), section=section)
    existing = next((p for p in [target, *target.parents] if p.exists()), Path("."))
    if not existing.is_dir():
        raise InputError(f"cannot write here: {existing} is not a folder", file=str(path), section=section)
    try:
        if existing == target:
            fd, probe = tempfile.mkstemp(prefix=".weave-sim-probe.", dir=existing)
            os.close(fd)
            os.unlink(probe)
        else:  # the folder is still to be made: can it be, in the nearest one there is?
            os.rmdir(tempfile.mkdtemp(prefix=".weave-sim-probe.", dir=existing))
    except OSError as exc:
        what = f"write into {existing}" if existing == target else f"create {target} in {existing}"
        raise InputError(f"cannot {what} ({exc.strerror or type(exc).__name__}); choose a writable folder",
                         file=str(path), section=section) from None
    return path


def write_text(path, text: str, encoding: str = "utf-8") -> None:
    """Write ``text`` to ``path`` atomically."""
    with atomic_path(path) as tmp:
        Path(tmp).write_text(text, encoding=encoding)


def write_bytes(path, data: bytes) -> None:
    """Write ``data`` to ``path`` atomically."""
    with atomic_path(path) as tmp:
        Path(tmp).write_bytes(data)


def link_or_copy(source, target) -> None:
    """Hard-link ``source`` as ``target`` (for files that are never changed afterwards: a catalogue's
    store, a sweep published beside its fit), else copy it; an existing ``target`` is an error."""
    try:
        os.link(source, target)
    except FileExistsError:
        raise
    except OSError:
        shutil.copyfile(source, target)
