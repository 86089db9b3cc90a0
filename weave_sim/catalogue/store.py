"""The content-addressed store of finished stages: ``SITE/.store/<address>/``.

A stage's address is the SHA-256 of what determines its output
(:func:`stage_address`): the stage, the weave-sim version, the draft file's bytes (its
optics are in it, in ``[PRIVATE WEAVE-SIM]``), the settings that shape this stage
(:meth:`weave_sim.catalogue.stages.Settings.relevant`) and the addresses of the stages it needs. The
same inputs give the same address, so a finished address is never computed again.

A stage is run into a private temporary folder and published by one ``os.rename`` onto its
address, with ``stage.json`` (its summary) inside: a folder at an address is always
complete. Two workers that finish the same stage (a task rerun after its worker was lost)
publish identical bytes; the second rename fails and its copy is dropped. Leftover
temporary folders of killed workers are removed when the next build starts (one build per
site at a time).
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import uuid
from importlib import metadata
from pathlib import Path

STORE = ".store"
SUMMARY = "stage.json"


def weave_sim_version() -> str:
    try:
        return metadata.version("weave-sim")
    except metadata.PackageNotFoundError:  # a source tree on sys.path, not installed
        return "source"


def file_sha256(path) -> str:
    digest = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def stage_address(stage: str, draft_sha256: str, settings: dict, needs: dict) -> str:
    """The content address (hex SHA-256) of a stage; ``needs`` maps needed stages to their addresses."""
    doc = {"stage": stage, "weave_sim": weave_sim_version(), "draft_sha256": draft_sha256,
           "settings": settings, "needs": dict(sorted(needs.items()))}
    return hashlib.sha256(json.dumps(doc, sort_keys=True).encode()).hexdigest()


class Store:
    """Finished stages under ``root`` (``SITE/.store``)."""

    def __init__(self, root):
        self.root = Path(root)

    def folder(self, address: str) -> Path:
        return self.root / address

    def summary(self, address: str) -> dict | None:
        """The summary of a finished stage, or None if it is not in the store."""
        try:
            return json.loads((self.folder(address) / SUMMARY).read_text())
        except (OSError, ValueError):
            return None

    def scratch(self, address: str) -> Path:
        """A new empty private folder to run a stage in."""
        path = self.root / ".tmp" / f"{address}-{uuid.uuid4().hex}"
        path.mkdir(parents=True)
        return path

    def publish(self, scratch: Path, address: str, summary: dict) -> bool:
        """Move a finished ``scratch`` folder onto ``address``; False if it was already there."""
        (scratch / SUMMARY).write_text(json.dumps(summary, indent=1, sort_keys=True) + "\n")
        try:
            os.rename(scratch, self.folder(address))
            return True
        except OSError:  # published meanwhile by another run of the same stage: same bytes
            shutil.rmtree(scratch, ignore_errors=True)
            if self.summary(address) is None:
                raise
            return False

    def clear_scratch(self) -> None:
        shutil.rmtree(self.root / ".tmp", ignore_errors=True)
