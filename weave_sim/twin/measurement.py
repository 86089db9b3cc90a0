"""A measured transmission (and reflection) as the configurations a simulation must reproduce.

A calibration (:mod:`weave_sim.twin.calibrate`) simulates only what the measurement has: its incident
directions (the lights) and its exit directions (the cameras), not the OGM-3 layout. Each
measured point is one (light, camera) pair of those; the simulated value there is the
tracer's scattered BSSTDF plus the ballistic (unscattered) part where the camera sees the
straight-through direction:

- a Klems file (LBNL BSDF XML): lights at the incident patch centres, cameras at the
  outgoing patch centres (the scattered part is smooth across a patch: its centre stands for
  the patch average), the ballistic part ``T_b / Λ`` on the straight-through patch (a
  patch-averaged delta, :func:`fit.klems.ballistic_diagonal`);
- a sweep CSV (docs/formats.md): its own light and camera directions, the ballistic peak smeared by
  the instrument (:meth:`sim.instrument.Instrument.ballistic_peak_at`; default 1° aperture
  and source).

Angles follow docs/formats.md (light on +z, transmission cameras z < 0).

Blocks and faces
----------------
A Klems file holds up to four blocks (:data:`BLOCKS`): ``"front T"``, ``"front R"``, ``"back T"`` and
``"back R"``, the face the light arrives at and the side it leaves on. :attr:`Measurement.blocks` holds
every one the file has, each a :class:`SideData` with its :attr:`SideData.face`. A back block is read in
the turned-over frame (:func:`fit.klems.read_klems_sweep`: the cloth turned half a turn about the weft,
x, so that the light is on +z again), where the Klems incident patch centres of the back face map onto
the same set of directions as the front's (patch (ϑ, φ) of the back is the front's (ϑ, −φ)): its points
index the same :attr:`Measurement.lights` (matched by direction), so a light index means one direction
in whichever frame its face is simulated in (the draft for the front, the draft turned over,
:func:`weave.turnover.turned_over`, for the back). :attr:`Measurement.transmission`,
:attr:`Measurement.reflection` and ``side("T"|"R")`` remain the front's. A sweep CSV has a front only.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from fit.klems import patch_vectors, read_klems, read_klems_sweep
from fit.klems_content import model_note, uniform_blocks
from fit.sources import load_sweep
from fit.sweep_data import SweepData
from sim.instrument import Instrument
from weave.errors import InputError

#: The blocks a measurement may hold, in this order: the face the light arrives at, then T (it leaves on the other
#: face) or R (the same face). :meth:`Measurement.side` also takes ``"T"`` and ``"R"`` for the front's two.
BLOCKS = ("front T", "front R", "back T", "back R")


def block_name(name: str) -> str:
    """The block name of ``name`` (one of :data:`BLOCKS`, or ``"T"`` / ``"R"`` for the front's); ValueError else."""
    full = {"T": "front T", "R": "front R"}.get(name, name)
    if full not in BLOCKS:
        raise ValueError(f"unknown block {name!r}: the blocks are {', '.join(BLOCKS)}")
    return full


#: Directions per outgoing Klems patch, (sin² ϑ, φ), whose mean stands for the patch average of the
#: scattered part (:meth:`fit.klems_basis.KlemsBasis.quadrature`).
CAMERA_QUADRATURE = (2, 2)


@dataclass
class SideData:
    """One measured side (T or R) mapped onto a light × camera grid.

    Attributes
    ----------
    data : fit.sweep_data.SweepData
        The measured points (``value`` in sr⁻¹).
    cameras : (C, 3) float
        Unit vectors towards the cameras (z < 0 for T).
    light_index, camera_index : (n,) int
        Each point's light (into :attr:`Measurement.lights`) and camera.
    ballistic_weight : (n,) float, sr⁻¹
        What one unit of T_b adds at each point (1/Λ on a Klems straight-through patch, the
        instrument's peak kernel for a sweep; 0 in reflection).
    camera_samples : (C, q, 3) float or None
        Directions over each camera's patch whose weighted mean stands for the patch average
        (:data:`CAMERA_QUADRATURE` points per Klems patch: a forward lobe narrower than a patch
        is overestimated many times at the patch centre); None: the cameras themselves.
    camera_weights : (C, q) float or None
        Their weights (summing to 1 per camera).
    face : {"front", "back"}
        The face the light arrives at (a back block's directions are in the turned-over frame).
    """

    data: SweepData
    cameras: np.ndarray
    light_index: np.ndarray
    camera_index: np.ndarray
    ballistic_weight: np.ndarray
    camera_samples: np.ndarray | None = None
    camera_weights: np.ndarray | None = None
    face: str = "front"

    def samples(self) -> tuple[np.ndarray, np.ndarray]:
        """``(directions (C q, 3), weights (C, q))`` to simulate for this side's cameras."""
        if self.camera_samples is None:
            return self.cameras, np.ones((len(self.cameras), 1))
        return self.camera_samples.reshape(-1, 3), self.camera_weights

    def points_of(self, lights: np.ndarray) -> np.ndarray:
        """Mask (n,) of the points whose light is among ``lights`` (indices)."""
        return np.isin(self.light_index, lights)


@dataclass
class Measurement:
    """A measured fabric: its lights, its transmission and (if the file has it) its reflection.

    Attributes
    ----------
    source : str
    kind : {"klems", "sweep"}
    lights : (L, 3) float
        Unit vectors towards the lights (z > 0), incidence at most the requested maximum.
    incidence_deg : (L,) float
        Their polar angles from the normal.
    transmission : SideData
        The front transmission (block ``"front T"``).
    reflection : SideData or None
        The front reflection (``"front R"``; None: the file has none).
    back_transmission, back_reflection : SideData or None
        The back blocks (``"back T"``, ``"back R"``), in the turned-over frame, their points on the same
        :attr:`lights` (module docstring); None where the file has none (always for a sweep).
    projected_solid_angle : (C,) float or None
        Λ of each outgoing Klems patch (hemispherical sums); None for a sweep.
    basis : fit.klems_basis.KlemsBasis or None
        The Klems file's angle basis; None for a sweep.
    model_sides : tuple of str
        The sides (``"T"``, ``"R"``) whose front block is a model, a straight-through term plus uniform
        diffuse light (:func:`fit.klems_content.uniform_blocks`), not an angle-resolved measurement.
    model_blocks : tuple of str
        The blocks (:data:`BLOCKS`) that are such a model, of those the measurement holds.
    model_note : str or None
        The one line that says so (:func:`fit.klems_content.model_note`), None for a measured file.
    """

    source: str
    kind: str
    lights: np.ndarray
    incidence_deg: np.ndarray
    transmission: SideData
    reflection: SideData | None
    projected_solid_angle: np.ndarray | None = None
    basis: object = None
    model_sides: tuple = ()
    model_note: str | None = None
    back_transmission: SideData | None = None
    back_reflection: SideData | None = None
    model_blocks: tuple = ()

    def side(self, name: str) -> SideData | None:
        """The measured block ``name`` (:data:`BLOCKS`; ``"T"`` or ``"R"``: the front's), None where the file
        has none."""
        return {"front T": self.transmission, "front R": self.reflection, "back T": self.back_transmission,
                "back R": self.back_reflection}[block_name(name)]

    @property
    def blocks(self) -> dict:
        """Every block the measurement holds: name (:data:`BLOCKS` order) -> :class:`SideData`."""
        return {name: self.side(name) for name in BLOCKS if self.side(name) is not None}

    def straight_through(self) -> np.ndarray:
        """The measured T_b per light (L,): at the point where one unit of T_b adds most (the
        straight-through patch or the instrument's peak), the value less the light's median
        scattered value, over that weight. An estimate: scattered light above the median there (a
        near-forward halo) counts as T_b."""
        side = self.transmission
        out = np.full(len(self.lights), np.nan)
        for k in range(len(self.lights)):
            sel = np.flatnonzero(side.light_index == k)
            if sel.size == 0 or side.ballistic_weight[sel].max() <= 0:
                continue
            top = sel[np.argmax(side.ballistic_weight[sel])]
            floor = float(np.median(side.data.value[sel]))
            out[k] = max(float(side.data.value[top]) - floor, 0.0) / float(side.ballistic_weight[top])
        return out

    def hemispherical(self, values, side: str = "T") -> np.ndarray | None:
        """Σ_o Λ_o f(o, i) per light from per-point values of a side or block (``side``: ``"T"``, ``"R"`` or one of
        :data:`BLOCKS`; NaN where a light has no points); None without patch solid angles (a sweep) or that
        block."""
        data = self.side(side)
        if self.projected_solid_angle is None or data is None:
            return None
        out = np.full(len(self.lights), np.nan)
        weights = self.projected_solid_angle[data.camera_index] * np.asarray(values, dtype=float)
        for k in range(len(self.lights)):
            sel = data.light_index == k
            if sel.any():
                out[k] = float(weights[sel].sum())
        return out


def load_measurement(path, incidence_max_deg: float = 50.0, instrument: Instrument | None = None) -> Measurement:
    """Read a measured Klems XML or sweep CSV for calibration.

    Raises
    ------
    InputError
        A missing or unreadable file, a file without a front transmission block (one line,
        naming the file), or no light within ``incidence_max_deg``.
    """
    path = Path(path)
    if not path.is_file():
        raise InputError("no such measurement file", file=str(path))
    if path.suffix.lower() == ".xml":
        return _klems(path, incidence_max_deg)
    return _sweep(path, incidence_max_deg, instrument or Instrument())


def _klems(path: Path, incidence_max_deg: float) -> Measurement:
    bsdf = read_klems(path)
    blocks = {(side, face) for side, face, band in bsdf.blocks if band == "visible"}
    if ("T", "front") not in blocks:
        raise InputError("the file has no front transmission block (Transmission Front, visible): a calibration "
                         "fits the fabric to its transmission", file=str(path), section="WavelengthData")
    basis = bsdf.basis
    t = read_klems_sweep(bsdf, "T", "front", incidence_max_deg=incidence_max_deg, averaging="centre")
    if not np.any(t.value > 0):
        raise InputError(f"the front transmission block holds no positive value up to {incidence_max_deg:g}° "
                         "incidence: nothing to calibrate on", file=str(path), section="Transmission Front")
    patches = np.unique(t.meta["incident_patch"])
    polar, phi = np.radians(basis.polar_deg), np.radians(basis.phi_deg)
    lights = patch_vectors(polar[patches], phi[patches], "incident", "T", "front")
    position = np.full(basis.size, -1)
    position[patches] = np.arange(patches.size)
    lam = basis.projected_solid_angle

    sub_polar, sub_phi, sub_weight = basis.quadrature(*CAMERA_QUADRATURE)

    def side_data(data: SweepData, side: str, face: str) -> SideData:
        turned = face == "back"
        cameras = patch_vectors(polar, phi, "outgoing", side, face, turned)
        samples = patch_vectors(sub_polar.ravel(), sub_phi.ravel(), "outgoing", side, face, turned)
        out = data.meta["outgoing_patch"]
        weight = np.where(data.meta["diagonal"], 1.0 / lam[out], 0.0) if side == "T" else np.zeros(out.size)
        return SideData(data=data, cameras=cameras, light_index=_light_index(data, lights, position, face, path),
                        camera_index=out, ballistic_weight=weight,
                        camera_samples=samples.reshape(*sub_polar.shape, 3), camera_weights=sub_weight, face=face)

    read = {"front T": side_data(t, "T", "front")}
    for name in BLOCKS[1:]:
        face, side = name.split()
        if (side, face) in blocks:
            read[name] = side_data(read_klems_sweep(bsdf, side, face, incidence_max_deg=incidence_max_deg,
                                                    averaging="centre"), side, face)
    found = uniform_blocks(bsdf)
    model_blocks = tuple(name for name in read if (name.split()[1], name.split()[0], "visible") in
                         {b.key for b in found})
    model_sides = tuple(name.split()[1] for name in model_blocks if name.startswith("front"))
    return Measurement(source=str(path), kind="klems", lights=lights, incidence_deg=basis.polar_deg[patches],
                       transmission=read["front T"], reflection=read.get("front R"), projected_solid_angle=lam,
                       basis=basis, model_sides=model_sides,
                       model_note=model_note(bsdf, found) if model_blocks else None,
                       back_transmission=read.get("back T"), back_reflection=read.get("back R"),
                       model_blocks=model_blocks)


def _light_index(data: SweepData, lights: np.ndarray, position: np.ndarray, face: str, path: Path) -> np.ndarray:
    """Each point's light (index into ``lights``): a front block's by its incident patch (``position``), a back
    block's by its direction in the turned-over frame, which is one of the front's (module docstring)."""
    if face == "front":
        return position[data.meta["incident_patch"]]
    cos = data.incident @ lights.T
    index = np.argmax(cos, axis=1)
    if not np.all(cos[np.arange(index.size), index] > 1.0 - 1e-9):
        raise InputError("the back blocks' incident directions are not the front's: not a Klems basis the "
                         "calibration can read", file=str(path), section="Transmission Back")
    return index


def _unique_rows(vectors: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(unique unit vectors, index of each row) up to 1e-9."""
    keys = np.round(vectors, 9)
    unique, inverse = np.unique(keys, axis=0, return_inverse=True)
    return unique / np.linalg.norm(unique, axis=1)[:, None], inverse.ravel()


def _sweep(path: Path, incidence_max_deg: float, instrument: Instrument) -> Measurement:
    try:
        t = load_sweep(path, side="T", incidence_max_deg=incidence_max_deg)
    except InputError as exc:
        raise InputError(f"no usable transmission block: {exc.message}", file=str(path)) from None
    lights, _ = _unique_rows(t.incident)

    def side_data(data: SweepData) -> SideData:
        cameras, camera_index = _unique_rows(data.outgoing)
        idx = np.array([np.argmin(np.linalg.norm(lights - v, axis=1)) for v in data.incident])
        weight = (instrument.ballistic_peak_at(1.0, data.incident, data.outgoing) if data.side == "T"
                  else np.zeros(len(data.value)))
        return SideData(data=data, cameras=cameras, light_index=idx, camera_index=camera_index,
                        ballistic_weight=np.asarray(weight, dtype=float))

    try:
        r = load_sweep(path, side="R", incidence_max_deg=incidence_max_deg)
    except InputError:
        r = None
    incidence = np.degrees(np.arccos(np.clip(lights[:, 2], -1.0, 1.0)))
    return Measurement(source=str(path), kind="sweep", lights=lights, incidence_deg=incidence,
                       transmission=side_data(t), reflection=side_data(r) if r is not None else None)
