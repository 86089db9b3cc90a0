"""Paths shared by the tests and ``conftest.py`` (a plain module: test modules import it, never conftest).

``tests/`` has no ``__init__.py``; pytest's default (prepend) import mode puts it on
``sys.path``, so ``from helpers import SAMPLES`` works as for ``tracer_tiles`` and
``sweep_standin``.
"""

from __future__ import annotations

from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
SAMPLES = REPO / "wif_samples"
"""The project's own WIF samples (always there)."""
SHARED_DATA = REPO.parent / "shared" / "data"
"""The public test data beside the checkout (tests reach it through the ``shared_data`` fixture)."""
MECHO = "bsdf/mecho_6216_measured_klems_aniso_high.xml"
"""The measured Mecho shade fabric (Klems XML), relative to :data:`SHARED_DATA`."""
SATINE = "bsdf/cgdb_2011-SA1_Satine5500_5pct_WhitePearl.xml"
"""The CGDB Satiné 5500 screen (a database model: direct term plus uniform diffuse), relative to :data:`SHARED_DATA`."""


def with_private(draft, **keys):
    """``draft`` with ``[PRIVATE WEAVE-SIM]`` keys added (``Fuzz_Sigma_t=2.5`` is the key ``fuzz sigma_t``,
    lower-cased as the reader stores it, on line 900 and after)."""
    import dataclasses

    private = dict(draft.private)
    private.update({k.replace("_", " ", 1).lower(): (str(v), 900 + i) for i, (k, v) in enumerate(keys.items())})
    return dataclasses.replace(draft, private=private)


def coloured_plain(path, warp=((0.8, 0.15, 0.1),) * 4 + ((1.0, 1.0, 1.0),) * 4, weft=((0.2, 0.3, 0.8),) * 8):
    """``wif_samples/plain.wif`` with other thread colours (default: red/white warp stripes, blue weft),
    saved as ``path``; returns ``path``."""
    import dataclasses

    import numpy as np

    from weave.wif import read_wif
    from weave.wif_writer import save_wif

    draft = read_wif(SAMPLES / "plain.wif")
    save_wif(dataclasses.replace(draft, warp_colors=np.asarray(warp, dtype=float),
                                 weft_colors=np.asarray(weft, dtype=float)), path)
    return path
