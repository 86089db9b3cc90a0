"""What a Klems file's blocks hold: an angle-resolved measurement, or a model of one.

Database products (CGDB files such as the Satiné 5500 screen) are built as a *straight-through term plus uniform
diffuse light*: in every incident column of the matrix, every value off the diagonal is the same number (the diffuse
part, f = T_diffuse / π), and the diagonal adds the direct part (T_direct / Λ_i on that patch). Such a block says
nothing about how the scattered light is distributed in angle; matching it tests the openness (the direct term per
incidence) and the hemispherical totals, and nothing angular. A measured file (the Mecho 6216 goniophotometer data)
varies along every column.

:func:`uniform_blocks` finds such blocks; :func:`model_note` is the one line that ``info``, ``fit`` and ``calibrate``
print for a file that has them (:func:`warn_if_model` as a warning).
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np

from fit.klems import KlemsBSDF, read_klems

UNIFORM_SPREAD = 1e-3
"""Largest (max − min) / max of a column's off-diagonal values still read as one constant. Files print 4-6
significant digits, so a constant written out reads back within ~1e-5; the measured Mecho file's columns spread by
0.62-0.996 of their maximum (median per block), far above."""

_SIDE_NAMES = {"T": "Transmission", "R": "Reflection"}


class ModelFileWarning(UserWarning):
    """A Klems block read as data is a model (direct term + uniform diffuse), not an angular measurement."""


@dataclass(frozen=True)
class UniformBlock:
    """A block whose every incident column is a diagonal term plus one constant.

    Attributes
    ----------
    key : (side, face, wavelength)
        As in :attr:`fit.klems.KlemsBSDF.blocks`.
    diffuse : (n,) float, sr⁻¹
        The constant of each incident column (the uniform diffuse BSDF, f = T_diffuse / π).
    direct : (n,) float
        The diagonal's excess over that constant times the patch's projected solid angle Λ_i: the direct
        (straight-through or mirror) fraction per incident patch, dimensionless.
    """

    key: tuple
    diffuse: np.ndarray
    direct: np.ndarray

    @property
    def label(self) -> str:
        """The block as the file names it, e.g. ``"Transmission Front (visible)"``."""
        side, face, wavelength = self.key
        return f"{_SIDE_NAMES[side]} {face.capitalize()} ({wavelength})"


def _off_diagonal(matrix) -> np.ndarray:
    """(n, n − 1): row i holds column i of an (n, n) matrix without its diagonal value."""
    matrix = np.asarray(matrix, dtype=float)
    n = matrix.shape[0]
    return matrix.T[~np.eye(n, dtype=bool)].reshape(n, n - 1)


def off_diagonal_spread(matrix) -> np.ndarray:
    """(max − min) / max of the off-diagonal values of each column of an (n, n) matrix, (n,); 0 for a zero column."""
    off = _off_diagonal(matrix)
    top = np.abs(off).max(axis=1)
    return (off.max(axis=1) - off.min(axis=1)) / np.where(top > 0, top, 1.0)


def uniform_blocks(bsdf: KlemsBSDF | str) -> list[UniformBlock]:
    """The blocks of a Klems file (a :class:`KlemsBSDF` or a path) that are a diagonal plus a constant per column,
    in the file's block order; empty for an angle-resolved file."""
    bsdf = bsdf if isinstance(bsdf, KlemsBSDF) else read_klems(bsdf)
    found = []
    for key, matrix in bsdf.blocks.items():
        if np.all(off_diagonal_spread(matrix) <= UNIFORM_SPREAD):
            diffuse = _off_diagonal(matrix).mean(axis=1)
            found.append(UniformBlock(key, diffuse, (np.diag(matrix) - diffuse) * bsdf.basis.projected_solid_angle))
    return found


def model_note(bsdf: KlemsBSDF | str, blocks: list[UniformBlock] | None = None) -> str | None:
    """One line naming the blocks that are a model (direct term plus uniform diffuse), or None when there are none;
    ``blocks``: :func:`uniform_blocks` of the file where the caller has them already."""
    bsdf = bsdf if isinstance(bsdf, KlemsBSDF) else read_klems(bsdf)
    blocks = uniform_blocks(bsdf) if blocks is None else blocks
    if not blocks:
        return None
    every = len(blocks) == len(bsdf.blocks)
    names = "every block" if every else ", ".join(b.label for b in blocks)
    return (f"{bsdf.source}: {names}: each incident column is a straight-through term plus one constant, a model "
            "(direct + uniform diffuse) rather than an angle-resolved measurement; it determines the openness and "
            "the hemispherical totals, nothing about the angular distribution")


def warn_if_model(bsdf: KlemsBSDF, side: str | None = None) -> None:
    """Warn (:class:`ModelFileWarning`, the :func:`model_note` line) when the file has model blocks; with ``side``,
    only when a block of that side is one (the one a fit is about to read)."""
    blocks = uniform_blocks(bsdf)
    if blocks and (side is None or any(b.key[0] == side for b in blocks)):
        warnings.warn(model_note(bsdf, blocks), ModelFileWarning, stacklevel=3)


def describe(bsdf: KlemsBSDF | str) -> dict:
    """A Klems file as ``weave-sim info`` shows it (JSON-able).

    Keys: ``source``, ``name``, ``manufacturer``, ``basis``, ``patches``, ``blocks`` (one dict per block in the file's
    order: ``side``, ``face``, ``wavelength``, ``label``, ``content`` (``"uniform model"`` or ``"angle-resolved"``),
    ``hemispherical_normal`` (directional-hemispherical T or R for the normal-incidence patch) and, for a uniform
    model, ``direct_normal`` (its diagonal's direct fraction there)), and ``note`` (:func:`model_note` or None).
    """
    bsdf = bsdf if isinstance(bsdf, KlemsBSDF) else read_klems(bsdf)
    found = uniform_blocks(bsdf)
    uniform = {b.key: b for b in found}
    normal = int(np.argmin(bsdf.basis.polar_deg))
    blocks = []
    for key, matrix in bsdf.blocks.items():
        side, face, wavelength = key
        entry = dict(side=side, face=face, wavelength=wavelength,
                     label=f"{_SIDE_NAMES[side]} {face.capitalize()} ({wavelength})",
                     content="uniform model" if key in uniform else "angle-resolved",
                     hemispherical_normal=float(bsdf.basis.projected_solid_angle @ matrix[:, normal]))
        if key in uniform:
            entry["direct_normal"] = float(uniform[key].direct[normal])
        blocks.append(entry)
    return dict(source=bsdf.source, name=bsdf.name, manufacturer=bsdf.manufacturer, basis=bsdf.basis.name,
                patches=bsdf.basis.size, blocks=blocks, note=model_note(bsdf, found) if uniform else None)


def format_description(doc: dict) -> str:
    """The text form of :func:`describe`."""
    lines = [f"{doc['source']}: {doc['name'] or '(no name)'}" + (f", {doc['manufacturer']}" if doc["manufacturer"]
                                                               else ""),
             f"  basis      {doc['basis']} ({doc['patches']} patches)"]
    for b in doc["blocks"]:
        direct = f", direct {round(b['direct_normal'], 4) + 0.0:.4f}" if "direct_normal" in b else ""
        lines.append(f"  block      {b['label']}: {b['content']}; hemispherical at normal incidence "
                     f"{b['hemispherical_normal']:.4f}{direct}")
    if doc["note"]:
        lines.append(f"  note       {doc['note'][len(doc['source']) + 2:]}")
    return "\n".join(lines)
