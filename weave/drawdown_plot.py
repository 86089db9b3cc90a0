"""The weavers' draft picture: threading, tie-up, treadling (or liftplan) and the coloured drawdown.

Layout (US convention, as FiberWorks and WeaveIt draw it): the threading runs along
the top with end 1 at the right and shaft 1 on the row nearest the drawdown; the
tie-up sits at the top right (treadle 1 at the left); the treadling (or the liftplan,
one column per shaft) runs down the right with pick 1 at the top; the drawdown fills
the rest, each cell in the colour of the thread on the face. End 1 at the right and
pick 1 at the top is the face seen in the sample frame turned by 180°, so a Z twill
(:func:`weave.analysis.weave_class`) shows as "/" here too.
"""

from __future__ import annotations

import textwrap
from pathlib import Path

import numpy as np

from weave.atomic import atomic_path
from weave.draft import Draft

#: Largest figure side, inches; cells shrink for large drafts so the picture stays this size.
MAX_FIGURE_IN = 14.0
#: Narrowest figure, inches (room for the title).
MIN_WIDTH_IN = 5.0
#: Preferred cell size, inches.
CELL_IN = 0.16
#: Cells that are drawn with grid lines at most (beyond, lines would hide the cells).
GRID_MAX_CELLS = 120

_MARK = np.array([0.12, 0.12, 0.14])    # filled cell of threading / tie-up / treadling
_EMPTY = np.array([1.0, 1.0, 1.0])


def _marks(filled: np.ndarray) -> np.ndarray:
    """(rows, cols) bool -> RGB image, dark where filled."""
    return np.where(filled[..., None], _MARK, _EMPTY)


def _membership(lists, n_rows: int, width: int) -> np.ndarray:
    """(n_rows, width + 1) bool: row r has column c when c is in ``lists[r]``."""
    out = np.zeros((n_rows, width + 1), dtype=bool)
    for r, values in enumerate(lists or []):
        out[r, [v for v in values if v <= width]] = True
    return out


def draft_panels(draft: Draft) -> dict:
    """The four images (RGB in 0-1) in the picture's orientation, and the right panel's name.

    Returns
    -------
    dict
        ``threading`` (shafts, ends), ``tieup`` (shafts, treadles) or None,
        ``right`` (picks, treadles or shafts), ``right_name`` and ``drawdown`` (picks, ends, 3).
    """
    colors = draft.face_colors()
    shafts = draft.shafts
    threading = _membership(draft.threading, draft.ends, shafts)[:, 1:].T       # (shafts, ends)
    flip = slice(None, None, -1)
    panels = {"drawdown": colors[:, flip], "threading": _marks(threading[flip, flip])}
    if draft.liftplan is not None:
        panels["tieup"] = None
        panels["right"] = _marks(_membership(draft.liftplan, draft.picks, shafts)[:, 1:])
        panels["right_name"] = "liftplan"
    else:
        tieup = _membership(draft.tieup, draft.treadles, shafts)[:, 1:].T       # (shafts, treadles)
        panels["tieup"] = _marks(tieup[flip])
        panels["right"] = _marks(_membership(draft.treadling, draft.picks, draft.treadles)[:, 1:])
        panels["right_name"] = "treadling"
    return panels


def render_drawdown(draft: Draft, path, dpi: int = 150) -> None:
    """Draw the draft picture to ``path`` (PNG, PDF, SVG by suffix), whole or not at all."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    panels = draft_panels(draft)
    shafts, right_cols = max(draft.shafts, 1), max(panels["right"].shape[1], 1)
    cols, rows = draft.ends + 1 + right_cols, draft.picks + 1 + shafts
    cell = min(CELL_IN, MAX_FIGURE_IN / max(cols, rows))
    width, height = max(cols * cell + 1.6, MIN_WIDTH_IN), rows * cell + 1.8
    mx, my = (width - cols * cell) / 2 / width, 0.9 / height  # margins as figure fractions; square cells
    fig = plt.figure(figsize=(width, height))
    grid = fig.add_gridspec(2, 2, width_ratios=[draft.ends, right_cols], height_ratios=[shafts, draft.picks],
                            wspace=2.0 / (draft.ends + right_cols), hspace=2.0 / (draft.picks + shafts),  # one cell
                            left=mx, right=1 - mx, bottom=my, top=1 - my)
    spots = {"threading": grid[0, 0], "tieup": grid[0, 1], "right": grid[1, 1], "drawdown": grid[1, 0]}
    names = {"threading": "threading", "tieup": "tie-up", "right": panels["right_name"],
             "drawdown": "drawdown"}
    for key, spot in spots.items():
        image = panels[key]
        ax = fig.add_subplot(spot)
        if image is None:
            ax.axis("off")
            continue
        ax.imshow(image, interpolation="nearest", aspect="auto")
        h, w = image.shape[:2]
        if max(h, w) <= GRID_MAX_CELLS:
            ax.set_xticks(np.arange(-0.5, w, 1), minor=True)
            ax.set_yticks(np.arange(-0.5, h, 1), minor=True)
            ax.grid(which="minor", color="0.6", linewidth=0.4)
            ax.tick_params(which="minor", length=0)
        ax.set_xticks([])
        ax.set_yticks([])
        if key in ("threading", "tieup"):
            ax.set_title(names[key], fontsize=8, loc="left")
        elif key == "drawdown":  # below, where nothing else is drawn
            ax.set_xlabel(names[key], fontsize=8, loc="left")
        else:  # to the right of the treadling or liftplan
            ax.yaxis.set_label_position("right")
            ax.set_ylabel(names[key], fontsize=8, loc="top")
    shed = "rising" if draft.rising_shed else "sinking"
    fig.suptitle(textwrap.fill(f"{draft.title or Path(draft.source).name}: {draft.ends} ends × {draft.picks} picks, "
                               f"{draft.shafts} shafts, {shed} shed (end 1 at right, pick 1 at top)",
                               int(width * 11)), fontsize=8)
    try:
        with atomic_path(path) as tmp:  # the temporary name hides the suffix: say the format
            fig.savefig(tmp, dpi=dpi, format=Path(path).suffix.lstrip(".").lower() or "png")
    finally:
        plt.close(fig)
