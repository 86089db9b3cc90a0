"""LBNL BSDF XML files (WINDOW format, Klems basis): read every block, map it to the sample frame of docs/formats.md.

File layout
-----------
``WindowElement/Optical/Layer`` holds a ``DataDefinition/AngleBasis`` (the Klems basis,
:mod:`fit.klems_basis`) and one ``WavelengthData`` per block, each naming its
``Wavelength`` (``Visible``, ``Solar``, …) and a ``WavelengthDataBlock`` whose
``WavelengthDataDirection`` is ``Transmission Front``, ``Transmission Back``,
``Reflection Front`` or ``Reflection Back`` and whose ``ScatteringData`` is an n × n
matrix of BSDF values in sr⁻¹ (the BSSTDF of docs/formats.md; files label reflection ``BTDF`` too, so the
direction, not the label, says which it is). With ``IncidentDataStructure`` =
``Columns`` each text row is one outgoing patch and each column one incident patch:
``matrix[o, i]``, columns = incident patch. ``Rows`` stores the transpose; both are read
into ``matrix[o, i]``.

Writing (:func:`write_klems`) follows the layout WINDOW writes (the CGDB files), which is
what pywincalc, LBNL's WinCalc engine behind WINDOW, reads: its parser (OpticsParser)
splits a whole ``ScatteringData`` text at one separator, the first of ``,``, ``;`` or a
space present, so values are written ``"v, "`` with a comma after every value including
each row's last (tab-separated text, as ``bsdf2klems`` writes, is one number to it and
gives its "Only LBNL/Klems Full is supported" refusal); and its dual-band layer needs all
four blocks in both the Visible and the Solar band, and non-empty ``Name``,
``Manufacturer`` and a ``Thickness`` with a unit (:func:`wincalc_problems` checks a file
for all of these without running pywincalc).

Directions (the WINDOW / Radiance convention, checked against Radiance's own reader in
the tests)
-----------
Radiance's BSDF frame R has its +z on the *back* (interior) side; "Front" means light
arriving from the front (exterior) side, −z_R. A Klems patch (ϑ, φ) of a block names

* the incident direction (towards the source) ``(−cos φ sin ϑ, −sin φ sin ϑ, ±cos ϑ)``,
  i.e. azimuth φ + 180° in R, on the side the light comes from, and
* the outgoing direction (towards the viewer) ``(cos φ sin ϑ, sin φ sin ϑ, ±cos ϑ)``,
  azimuth φ in R, on the side the light leaves to,

with φ counter-clockwise about +z_R. Hence in transmission the same patch index in and
out is the straight-through direction (outgoing = −incident: the diagonal of a T
matrix), and in reflection it is the mirror direction.

the sample frame of docs/formats.md has the front at +z. The sample frame is R turned half a turn about its
x axis, ``(x, y, z)_sample = (x, −y, −z)_R``: a proper rotation, so the handedness of a
twill survives. A front block's incident patch (ϑ, φ) is then the light at elevation
90° − ϑ, azimuth 180° − φ; its outgoing patch the camera at elevation 90° − ϑ (back side
for T), azimuth −φ. For a *back* block the light is on −z; :func:`read_klems_sweep`
turns the sample over (half a turn about the weft, x) so that the light is on +z as
:class:`fit.sweep_data.SweepData` expects. That frame is R itself: light azimuth φ + 180°,
camera azimuth φ.

Patch averages or patch centres
-------------------------------
A Klems value is the BSDF averaged over both patches, weighted by projected solid
angle. :func:`read_klems_sweep` with ``averaging="patch"`` (default) attaches
quadrature points over the outgoing and the incident patch, so that a fit compares the
model's *patch average* with the value. That is the physically right comparison and
the one that keeps energy: patches are 10–15° wide, and the straight-through lobe of
an open weave is far narrower, so its value at a patch centre says nothing about the
light the patch holds. Off the diagonal the points are an even grid in projected
solid angle (:meth:`fit.klems_basis.KlemsBasis.quadrature`); on the diagonal, where
the lobe peaks inside the patch, the incident direction is the patch centre and the
outgoing points lie on rings about the straight-through (or mirror) direction
(:meth:`fit.klems_basis.KlemsBasis.peak_quadrature`), which integrate a lobe of any
width down to g ≈ 0.999. What this still misses for narrow lobes (g ≳ 0.9) is the
leak of the lobe over the patch edge for incident directions away from the centre: the
diagonal comes out 15–40 % high and its neighbours low (tested against a Monte Carlo
patch average). ``averaging="centre"`` evaluates at patch centres only: cheaper, the
usual shortcut, but for the measured Mecho fabric it puts only a third of the
transmitted energy into the fit (T at normal incidence 0.0065 against the file's
0.0179; patch averaging: 0.0133) at the same log₁₀ RMS (0.200 against 0.202).
"""

from __future__ import annotations

import dataclasses
import re
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from fit.sweep_data import SweepData
from fit.direction_pairs import DirectionPairs
from fit.hemisphere import KLEMS_CLOSURE_NODES
from fit.klems_basis import FULL, FULL_NAME, KlemsBasis
from weave.errors import InputError
from weave.frame import angles, polar_deg
from weave.turnover import FACES

SIDES = {"Transmission": "T", "Reflection": "R"}
NAMESPACE = "http://windows.lbl.gov"


# ---------------------------------------------------------------------------------------
# Directions
# ---------------------------------------------------------------------------------------
def outgoing_face(side: str, face: str) -> str:
    """The hemisphere light leaves to: the other face in transmission, the same in reflection."""
    return face if side == "R" else ("back" if face == "front" else "front")


def _radiance_vectors(polar, phi, role: str, hemisphere: str) -> np.ndarray:
    """Unit vectors in Radiance's frame R (+z_R = back) for Klems angles in radians."""
    sign = 1.0 if hemisphere == "back" else -1.0
    azimuth_sign = -1.0 if role == "incident" else 1.0
    st = np.sin(polar)
    return np.stack(np.broadcast_arrays(azimuth_sign * np.cos(phi) * st, azimuth_sign * np.sin(phi) * st,
                                        sign * np.cos(polar)), axis=-1)


def _frame_flip(turned: bool) -> np.ndarray:
    """Diagonal of the map R -> the frame used: sample frame (x, −y, −z), or R itself when turned over."""
    return np.array([1.0, 1.0, 1.0]) if turned else np.array([1.0, -1.0, -1.0])


def patch_vectors(polar, phi, role: str, side: str, face: str, turned: bool = False) -> np.ndarray:
    """Klems angles -> unit vectors in the sample frame of docs/formats.md.

    Parameters
    ----------
    polar, phi : array, radians
        Klems polar angle and azimuth.
    role : {"incident", "outgoing"}
        Incident vectors point towards the light, outgoing towards the viewer.
    side : {"T", "R"}
    face : {"front", "back"}
        The face the light arrives at.
    turned : bool
        For back blocks: give vectors in the turned-over frame (light on +z) instead of
        the sample frame (light on −z).

    Returns
    -------
    (..., 3) float
    """
    hemisphere = face if role == "incident" else outgoing_face(side, face)
    return _radiance_vectors(polar, phi, role, hemisphere) * _frame_flip(turned)


def vector_patches(basis: KlemsBasis, vectors, role: str, turned: bool = False) -> np.ndarray:
    """Inverse of :func:`patch_vectors`: the patch index (int array) each unit vector falls in."""
    r = np.asarray(vectors, dtype=float) * _frame_flip(turned)
    if role == "incident":
        r = r * np.array([-1.0, -1.0, 1.0])
    polar = polar_deg(r)
    phi = np.degrees(np.arctan2(r[..., 1], r[..., 0]))
    return basis.patch_index(polar, phi)


# ---------------------------------------------------------------------------------------
# The file as data
# ---------------------------------------------------------------------------------------
@dataclass
class KlemsBSDF:
    """Every block of an LBNL BSDF XML file.

    Attributes
    ----------
    basis : KlemsBasis
    blocks : dict
        ``(side, face, wavelength) -> (n, n) float`` matrices in sr⁻¹, ``matrix[o, i]``
        (columns = incident patch); side ``"T"``/``"R"``, face ``"front"``/``"back"`` (where
        the light arrives), wavelength lower-case (``"visible"``, ``"solar"``).
    name, manufacturer : str
        From ``Material``.
    source : str
        The file read.
    meta : dict
        Other ``Material`` fields and the file's header comment.
    """

    basis: KlemsBasis
    blocks: dict
    name: str = ""
    manufacturer: str = ""
    source: str = ""
    meta: dict = field(default_factory=dict)

    def block(self, side: str = "T", face: str = "front", wavelength: str = "visible") -> np.ndarray:
        """The matrix ``[o, i]`` of one block; InputError naming what the file has when it is absent."""
        key = (side, face, wavelength.lower())
        if key not in self.blocks:
            have = ", ".join(f"{s} {f} {w}" for s, f, w in sorted(self.blocks)) or "none"
            raise InputError(f"no {'Transmission' if side == 'T' else 'Reflection'} {face.capitalize()} block "
                             f"for wavelength {wavelength!r} (the file has: {have})",
                             file=self.source, section="WavelengthData")
        return self.blocks[key]

    def hemispherical(self, side: str = "T", face: str = "front", wavelength: str = "visible") -> np.ndarray:
        """Directional-hemispherical T or R per incident patch: Σ_o f[o, i] Λ_o, (n,)."""
        return self.basis.projected_solid_angle @ self.block(side, face, wavelength)


def _strip_namespaces(root: ET.Element) -> None:
    for element in root.iter():
        if isinstance(element.tag, str) and "}" in element.tag:
            element.tag = element.tag.split("}", 1)[1]


def _text(element: ET.Element | None) -> str:
    return (element.text or "").strip() if element is not None else ""


def _float(text: str, what: str, path, section: str) -> float:
    try:
        return float(text)
    except ValueError:
        raise InputError(f"{what} is not a number: {text!r}", file=str(path), section=section) from None


def _read_basis(layer: ET.Element, path) -> KlemsBasis:
    section = "DataDefinition/AngleBasis"
    basis_el = layer.find("DataDefinition/AngleBasis")
    if basis_el is None:
        raise InputError("no angle basis (a tensor-tree or non-WINDOW BSDF file? only Klems bases are read)",
                         file=str(path), section=section)
    name = _text(basis_el.find("AngleBasisName"))
    if not name.startswith("LBNL/Klems"):
        raise InputError(f"angle basis {name!r} is not a Klems basis (LBNL/Klems Full, Half or Quarter)",
                         file=str(path), section=section)
    centres, bounds, n_phi = [], [], []
    for block in basis_el.findall("AngleBasisBlock"):
        centres.append(_float(_text(block.find("Theta")), "Theta", path, section))
        lower = _float(_text(block.find("ThetaBounds/LowerTheta")), "LowerTheta", path, section)
        upper = _float(_text(block.find("ThetaBounds/UpperTheta")), "UpperTheta", path, section)
        if bounds and abs(bounds[-1] - lower) > 1e-9:
            raise InputError(f"Theta (polar-angle) bands are not contiguous ({bounds[-1]} then {lower})",
                             file=str(path), section=section)
        bounds = (bounds or [lower]) + [upper]
        count = _float(_text(block.find("nPhis")), "nPhis", path, section)
        if count != int(count):
            raise InputError(f"nPhis must be a whole number, got {count}", file=str(path), section=section)
        n_phi.append(int(count))
    try:
        basis = KlemsBasis(name, tuple(centres), tuple(bounds), tuple(n_phi))
    except ValueError as exc:
        raise InputError(f"angle basis {name!r}: {exc}", file=str(path), section=section) from None
    if name == FULL_NAME and basis != FULL:
        raise InputError(f"{FULL_NAME} basis differs from the standard 145-patch one", file=str(path),
                         section=section)
    return basis


def _read_matrix(data_block: ET.Element, n: int, rows_incident: bool, path, section: str) -> np.ndarray:
    text = _text(data_block.find("ScatteringData"))
    tokens = [t for t in re.split(r"[\s,]+", text) if t]
    if len(tokens) != n * n:
        raise InputError(f"ScatteringData holds {len(tokens)} values, the {n}-patch basis needs {n * n}",
                         file=str(path), section=section)
    try:
        values = np.array(tokens, dtype=float)
    except ValueError:
        bad = next(t for t in tokens if not re.fullmatch(r"[-+]?(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?", t))
        raise InputError(f"ScatteringData value {bad!r} is not a number", file=str(path), section=section) from None
    if not np.all(np.isfinite(values)):
        raise InputError("ScatteringData holds non-finite values", file=str(path), section=section)
    if np.any(values < 0):
        raise InputError(f"ScatteringData holds negative BSDF values (min {values.min():.4g})", file=str(path),
                         section=section)
    matrix = values.reshape(n, n)
    return matrix.T if rows_incident else matrix


def read_klems(path) -> KlemsBSDF:
    """Read every block of an LBNL WINDOW-format BSDF XML file (Klems basis).

    Parameters
    ----------
    path : str or Path

    Returns
    -------
    KlemsBSDF

    Raises
    ------
    InputError
        Not XML, no Klems basis, a block that names another basis, a matrix of the wrong
        size or with non-numeric or negative values, or no data block at all: one line
        naming the file and the section.
    """
    path = Path(path)
    try:
        raw = path.read_bytes()
    except OSError as exc:
        raise InputError(f"cannot read: {exc.strerror or exc}", file=str(path)) from None
    try:
        root = ET.fromstring(raw)
    except ET.ParseError as exc:
        raise InputError(f"not well-formed XML ({exc})", file=str(path), line=exc.position[0]) from None
    _strip_namespaces(root)
    if root.tag != "WindowElement":
        raise InputError(f"root element is <{root.tag}>, an LBNL BSDF file has <WindowElement>", file=str(path),
                         section="WindowElement")
    layer = next((el for el in root.iter("Layer") if el.find("WavelengthData") is not None), None)
    if layer is None:
        raise InputError("no Layer with WavelengthData blocks", file=str(path), section="Optical/Layer")
    basis = _read_basis(layer, path)
    structure = _text(layer.find("DataDefinition/IncidentDataStructure")) or "Columns"
    if structure not in ("Columns", "Rows"):
        raise InputError(f"IncidentDataStructure {structure!r} is neither Columns nor Rows", file=str(path),
                         section="DataDefinition/IncidentDataStructure")
    blocks = {}
    for wavelength_data in layer.findall("WavelengthData"):
        wavelength = _text(wavelength_data.find("Wavelength")).lower() or "visible"
        for data_block in wavelength_data.findall("WavelengthDataBlock"):
            direction = _text(data_block.find("WavelengthDataDirection"))
            section = f"WavelengthDataBlock {direction!r} ({wavelength})"
            words = direction.split()
            if len(words) != 2 or words[0] not in SIDES or words[1].lower() not in FACES:
                raise InputError("WavelengthDataDirection must be Transmission|Reflection Front|Back",
                                 file=str(path), section=section)
            for tag in ("ColumnAngleBasis", "RowAngleBasis"):
                named = _text(data_block.find(tag))
                if named and named != basis.name:
                    raise InputError(f"{tag} {named!r} is not the file's basis {basis.name!r}", file=str(path),
                                     section=section)
            key = (SIDES[words[0]], words[1].lower(), wavelength)
            if key in blocks:
                raise InputError("block appears twice", file=str(path), section=section)
            blocks[key] = _read_matrix(data_block, basis.size, structure == "Rows", path, section)
    if not blocks:
        raise InputError("no WavelengthDataBlock with ScatteringData", file=str(path), section="WavelengthData")
    material = layer.find("Material")
    meta = {el.tag: _text(el) for el in (material if material is not None else [])}
    header = re.search(rb"<!--(.*?)-->", raw[:4096], re.S)
    if header:
        meta["comment"] = header.group(1).decode("utf-8", "replace").strip()
    return KlemsBSDF(basis, blocks, meta.pop("Name", ""), meta.pop("Manufacturer", ""), str(path), meta)


def _wincalc_split(text: str) -> list[str]:
    """ScatteringData text split as pywincalc's parser (LBNL OpticsParser) splits it.

    It takes one separator for the whole text, the first of ``,``, ``;`` and a space that
    occurs (``,`` when none does), and reads the number at the start of each piece.
    """
    separator = next((c for c in ",; " if c in text), ",")
    pieces = text.split(separator)
    if pieces and pieces[-1].strip() == "":
        pieces = pieces[:-1]  # std::getline yields no piece after a trailing separator
    return pieces


def wincalc_problems(path) -> list[str]:
    """Why pywincalc (WINDOW's engine) would refuse or crash on a Klems file: [] when it reads it.

    Checks what its parser and its dual-band BSDF layer require, read from the file's
    text (so no crash here): non-empty ``Name`` and ``Manufacturer`` (empty ones crash
    the parser), a ``Thickness`` in millimetres or metres (without a ``unit`` it fails),
    a 145 × 145 full-basis matrix for each of Transmission/Reflection Front/Back in both
    the Visible and the Solar band, each as its separator rule splits it
    (:func:`_wincalc_split`: tab-separated text is one number).
    """
    path = Path(path)
    root = ET.fromstring(path.read_bytes())
    _strip_namespaces(root)
    layer = root.find("Optical/Layer")
    if layer is None:
        return ["no Optical/Layer"]
    problems = []
    material = layer.find("Material")
    for tag in ("Name", "Manufacturer"):
        if material is None or not _text(material.find(tag)):
            problems.append(f"empty or missing Material/{tag} (pywincalc's parser crashes: segmentation fault)")
    thickness = material.find("Thickness") if material is not None else None
    if thickness is None or (thickness.get("unit") or "").lower() not in ("millimeter", "meter"):
        problems.append("Material/Thickness without unit=\"Millimeter\" or \"Meter\" (pywincalc raises)")
    found = {}
    for wavelength_data in layer.findall("WavelengthData"):
        band = _text(wavelength_data.find("Wavelength")).lower()
        block = wavelength_data.find("WavelengthDataBlock")
        if block is None:
            continue
        direction = _text(block.find("WavelengthDataDirection")).lower()
        values = _wincalc_split(_text(block.find("ScatteringData")))
        bases = {_text(block.find(tag)) for tag in ("ColumnAngleBasis", "RowAngleBasis")}
        found[(band, direction)] = (len(values), bases)
    for band in ("visible", "solar"):
        for direction in ("transmission front", "transmission back", "reflection front", "reflection back"):
            if (band, direction) not in found:
                problems.append(f"no {direction.title()} block in the {band.title()} band")
                continue
            count, bases = found[(band, direction)]
            if bases != {FULL_NAME}:
                problems.append(f"{band} {direction}: angle basis {sorted(bases)} is not {FULL_NAME}")
            elif count != FULL.size ** 2:
                problems.append(f"{band} {direction}: ScatteringData splits into {count} values, not "
                                f"{FULL.size ** 2} (pywincalc splits at the first of ',', ';', ' ' present)")
    return problems


# ---------------------------------------------------------------------------------------
# A block as a sweep
# ---------------------------------------------------------------------------------------
def read_klems_sweep(path, side: str = "T", face: str = "front", wavelength: str = "visible",
                     incidence_max_deg: float | None = None, averaging: str = "patch",
                     quadrature: tuple[int, int] = (3, 3),
                     incident_quadrature: tuple[int, int] = (2, 2)) -> SweepData:
    """One block of a Klems file as :class:`~fit.sweep_data.SweepData` in the sample frame of docs/formats.md.

    Every (incident patch, outgoing patch) pair is one point, incident patch outer.
    Back blocks are given with the sample turned over about the weft (x) axis, so the
    light is on +z (see the module docstring).

    Parameters
    ----------
    path : str, Path or KlemsBSDF
        The file, or a file already read by :func:`read_klems`.
    side : {"T", "R"}
    face : {"front", "back"}
        Where the light arrives.
    wavelength : str
        ``"visible"`` or ``"solar"`` (whatever the file names).
    incidence_max_deg : float, optional
        Keep incident patches whose centre ϑ (from the normal) is at most this.
    averaging : {"patch", "centre"}
        ``"patch"``: attach quadrature over both patches (model averaged per patch, as
        a Klems value is); ``"centre"``: patch centres only.
    quadrature, incident_quadrature : (int, int)
        Points per patch in (sin² ϑ, φ) for the outgoing and the incident patch.

    Returns
    -------
    SweepData
        ``meta`` holds ``incident_patch``, ``outgoing_patch`` (int arrays),
        ``projected_solid_angle`` of the outgoing patch (sr), ``diagonal`` (same patch
        in and out: straight-through in T, mirror in R), the block and the frame.
    """
    if side not in ("T", "R"):
        raise InputError(f"side must be T or R, got {side!r}", section="--side")
    if face not in FACES:
        raise InputError(f"face must be front or back, got {face!r}", section="--face")
    if averaging not in ("patch", "centre"):
        raise InputError(f"averaging must be 'patch' or 'centre', got {averaging!r}", section="--averaging")
    bsdf = path if isinstance(path, KlemsBSDF) else read_klems(path)
    matrix = bsdf.block(side, face, wavelength)
    basis = bsdf.basis
    turned = face == "back"
    incident_patches = np.arange(basis.size)
    if incidence_max_deg is not None:
        incident_patches = incident_patches[basis.polar_deg <= incidence_max_deg + 1e-9]
        if incident_patches.size == 0:
            raise InputError(f"no incident patch within {incidence_max_deg}° of the normal",
                             section="--incidence-max")
    inc = np.repeat(incident_patches, basis.size)
    out = np.tile(np.arange(basis.size), incident_patches.size)
    polar, phi = np.radians(basis.polar_deg), np.radians(basis.phi_deg)
    incident = patch_vectors(polar[inc], phi[inc], "incident", side, face, turned)
    outgoing = patch_vectors(polar[out], phi[out], "outgoing", side, face, turned)
    light_el, light_az, _ = angles(incident)
    cam_el, cam_az, _ = angles(outgoing)
    extra = {}
    if averaging == "patch":
        qt, qp, qw = basis.quadrature(*quadrature)
        it, ip, iw = basis.quadrature(*incident_quadrature)
        # the diagonal (straight-through / mirror pair): incident at the centre, outgoing on rings about it
        diagonal = inc == out
        rt, rp, rw = basis.peak_quadrature(qt.shape[1])
        qt, qp, qw = (np.where(diagonal[:, None], a[out], b[out]) for a, b in ((rt, qt), (rp, qp), (rw, qw)))
        it, ip = (np.where(diagonal[:, None], centre[inc, None], a[inc]) for a, centre in ((it, polar), (ip, phi)))
        extra = dict(outgoing_quadrature=patch_vectors(qt, qp, "outgoing", side, face, turned),
                     quadrature_weights=qw,
                     incident_quadrature=patch_vectors(it, ip, "incident", side, face, turned),
                     incident_weights=iw[inc])
    meta = dict(bsdf.meta, format="LBNL BSDF XML", basis=basis.name, material=bsdf.name,
                manufacturer=bsdf.manufacturer, block=(side, face, wavelength.lower()), averaging=averaging,
                frame="turned over about x (light on +z)" if turned else "sample",
                incident_patch=inc, outgoing_patch=out, diagonal=inc == out,
                projected_solid_angle=basis.projected_solid_angle[out], incidence_max_deg=incidence_max_deg)
    return SweepData(incident=incident, outgoing=outgoing, value=matrix[out, inc].copy(), stderr=None,
                     clipped=np.zeros(inc.size, dtype=bool), side=side, light_elevation_deg=light_el,
                     light_azimuth_deg=light_az, camera_elevation_deg=cam_el, camera_azimuth_deg=cam_az,
                     source=bsdf.source, meta=meta, **extra)


# ---------------------------------------------------------------------------------------
# A model as Klems matrices, and the file
# ---------------------------------------------------------------------------------------
def model_matrix(model, params, side: str = "T", face: str = "front", basis: KlemsBasis = FULL,
                 quadrature: tuple[int, int] = (4, 4), incident_quadrature: tuple[int, int] = (4, 4)) -> np.ndarray:
    """A model averaged over every pair of Klems patches: the matrix ``[o, i]``, sr⁻¹.

    Each value is the mean of f over the incident patch's and the outgoing patch's
    quadrature points (uniform in projected solid angle), the same average a Klems
    value is. A lobe narrower than the point spacing (g ≳ 0.9) is not resolved by such
    points, so the value of the patch the lobe points into (the diagonal: straight
    through in T, mirror in R) is then set by energy instead: it receives what the
    model's exact directional-hemispherical integral (``model.hemispherical``) leaves
    after the other patches, Σ_o f[o, i] Λ_o = mean over the incident points of
    T(ω_i). Every column therefore carries the model's energy exactly.

    Parameters
    ----------
    model : fit.models.Model
        ``model.evaluate_geometry(params, DirectionPairs, jacobian=False)`` with the light on +z.
    params : (p,) float
        Its physical parameters.
    side : {"T", "R"}
    face : {"front", "back"}
        The face the light arrives at; a back block evaluates ``model`` in the
        turned-over frame (as fitted to a back block by :func:`read_klems_sweep`).
    basis : KlemsBasis
    quadrature, incident_quadrature : (int, int)
        Points per patch in (sin² ϑ, φ), outgoing and incident.

    Returns
    -------
    (n, n) float
    """
    turned = face == "back"
    it, ip, iw = basis.quadrature(*incident_quadrature)
    ot, op, ow = basis.quadrature(*quadrature)
    incident = patch_vectors(it, ip, "incident", side, face, turned)    # (n, p, 3)
    outgoing = patch_vectors(ot, op, "outgoing", side, face, turned)    # (n, q, 3)
    n, p, q = basis.size, it.shape[1], ot.shape[1]
    out_flat = outgoing.reshape(-1, 3)
    weights = iw[:, :, None, None] * ow[None, None, :, :]                # (n_in, p, n_out, q)
    matrix = np.empty((n, n))
    for i in range(n):  # one incident patch at a time keeps memory at n·p·q points
        # its p points each with every outgoing point; the lobe frames once per direction, not per pair
        f = model.evaluate_geometry(params, DirectionPairs.product(incident[i], out_flat), jacobian=False)[0]
        matrix[:, i] = np.einsum("pnq,pnq->n", weights[i], f.reshape(p, n, q))
    # energy closure on the diagonal (see above)
    total = (model.hemispherical(params, incident.reshape(-1, 3), warn=False, nodes=KLEMS_CLOSURE_NODES)
             .reshape(n, p) * iw).sum(axis=1)
    lam = basis.projected_solid_angle
    diagonal = np.arange(n)
    matrix[diagonal, diagonal] += (total - lam @ matrix) / lam
    return np.clip(matrix, 0.0, None)


def reciprocal_back(front: np.ndarray, basis: KlemsBasis = FULL) -> np.ndarray:
    """Back transmission from front transmission by reciprocity, f_back(l, c) = f_front(c, l).

    A back-incident patch i (light l) is the front-outgoing direction of patch i turned
    by 180° in azimuth, i*, and a front-outgoing patch o is the front-incident patch o*,
    so ``back[o, i] = front[i*, o*]``, exactly, for the matrices as well as the model.
    """
    star = basis.patch_index(basis.polar_deg, basis.phi_deg + 180.0)
    return front[np.ix_(star, star)].T


_BLOCK_NAMES = {("T", "front"): "Transmission Front", ("T", "back"): "Transmission Back",
                ("R", "front"): "Reflection Front", ("R", "back"): "Reflection Back"}
#: The bands WINDOW writes, with the spectra it names for them (as in the CGDB files).
BANDS = {"visible": ("Visible", "CIE Illuminant D65 1nm.ssp", "ASTM E308 1931 Y.dsp"),
         "solar": ("Solar", "ISO8859-1", "None")}


def ballistic_diagonal(t_ballistic, basis: KlemsBasis = FULL) -> np.ndarray:
    """The unscattered (ballistic) part of a transmission matrix: a diagonal, sr⁻¹.

    Light that crosses unscattered leaves in the straight-through direction, which lies
    in the incident patch's own index (the diagonal of a T matrix, exactly, for every
    direction within the patch). A patch-averaged delta of power T_b in patch i is
    therefore ``T_b[i] / Λ_i`` on the diagonal and nothing elsewhere: Σ_o f[o, i] Λ_o gains
    T_b[i], and WINDOW's direct-direct transmittance (diagonal × Λ) is T_b.

    Parameters
    ----------
    t_ballistic : (n,) float
        T_b averaged over each front-incident patch (:func:`patch_average`).
    """
    t_ballistic = np.asarray(t_ballistic, dtype=float)
    if t_ballistic.shape != (basis.size,) or not np.all(np.isfinite(t_ballistic)):
        raise ValueError(f"t_ballistic must hold {basis.size} finite values, one per incident patch")
    return np.diag(np.clip(t_ballistic, 0.0, 1.0) / basis.projected_solid_angle)


def patch_average(function, basis: KlemsBasis = FULL, quadrature: tuple[int, int] = (4, 4),
                  face: str = "front") -> np.ndarray:
    """A function of the light direction averaged over each incident patch (projected solid angle).

    Parameters
    ----------
    function : callable
        ``function(incident (m, 3)) -> (m,)``, unit vectors towards the light in docs/formats.md's
        frame (light on +z; for ``face="back"`` in the turned-over frame, also on +z).
    quadrature : (int, int)
        Points per patch in (sin² ϑ, φ).

    Returns
    -------
    (n,) float
    """
    polar, phi, weights = basis.quadrature(*quadrature)
    vectors = patch_vectors(polar, phi, "incident", "T", face, turned=face == "back")
    values = np.asarray(function(vectors.reshape(-1, 3)), dtype=float).reshape(polar.shape)
    return (values * weights).sum(axis=1)


@dataclass
class KlemsMaterial:
    """The ``Material`` block of an LBNL BSDF XML file, in WINDOW's order.

    Attributes
    ----------
    name, manufacturer : str
        Never empty: pywincalc's parser dereferences the text of both (an empty
        ``<Manufacturer></Manufacturer>`` crashes it).
    thickness_mm : float
        Layer thickness (the yarn tile's, for a simulated fabric).
    openness : float, optional
        ``PermeabilityFactor``: the open fraction WINDOW uses for air flow through the
        layer, here the ballistic transmittance at normal incidence (the direct-direct
        openness an optical measurement reports).
    conductivity, emissivity_front, emissivity_back, ir_transmittance : float, optional
        ``ThermalConductivity`` (W/m·K), ``EmissivityFront/Back``, ``TIR``: thermal
        infrared properties WINDOW's thermal model needs; written only when given.
    device_type : str
    """

    name: str = "weave-sim fabric"
    manufacturer: str = "weave-sim"
    thickness_mm: float = 0.0
    openness: float | None = None
    conductivity: float | None = None
    emissivity_front: float | None = None
    emissivity_back: float | None = None
    ir_transmittance: float | None = None
    device_type: str = "Other"

    @classmethod
    def woven(cls, name: str, manufacturer: str, thickness_mm: float, openness: float | None,
              yarn_emissivity: float = 0.9, yarn_ir_transmittance: float = 0.0,
              conductivity: float = 0.15) -> "KlemsMaterial":
        """A woven layer with WINDOW's woven-shade estimates of its thermal IR properties.

        ε = ε_yarn (1 − O) and τ_IR = O + τ_yarn (1 − O) for openness O (the relations the
        CGDB woven screens follow, e.g. Satiné 5500: O 0.0499, ε 0.796, TIR 0.109). The
        yarn's ε, τ_IR and the conductivity are assumptions (not simulated: the tracer is
        optical only), defaults those of a polyester-type screen.
        """
        o = 0.0 if openness is None else float(np.clip(openness, 0.0, 1.0))
        emissivity = yarn_emissivity * (1.0 - o)
        return cls(name=name, manufacturer=manufacturer, thickness_mm=thickness_mm, openness=openness,
                   conductivity=conductivity, emissivity_front=emissivity, emissivity_back=emissivity,
                   ir_transmittance=o + yarn_ir_transmittance * (1.0 - o))

    def xml(self) -> str:
        def number(tag, value, attribute=""):
            return f"\t\t\t<{tag}{attribute}>{value:.6g}</{tag}>\n" if value is not None else ""

        return ("\t\t<Material>\n"
                f"\t\t\t<Name>{_xml_escape(self.name.strip() or 'weave-sim fabric')}</Name>\n"
                f"\t\t\t<Manufacturer>{_xml_escape(self.manufacturer.strip() or 'weave-sim')}</Manufacturer>\n"
                + number("Thickness", float(self.thickness_mm), ' unit="Millimeter"')
                + f"\t\t\t<DeviceType>{_xml_escape(self.device_type)}</DeviceType>\n"
                + number("ThermalConductivity", self.conductivity)
                + number("EmissivityFront", self.emissivity_front)
                + number("EmissivityBack", self.emissivity_back)
                + number("TIR", self.ir_transmittance)
                + number("PermeabilityFactor", self.openness)
                + "\t\t</Material>\n")


def _xml_escape(text: str) -> str:
    return (str(text).replace("&", "&amp;").replace("<", "&lt;").replace(">", "&gt;")
            .replace('"', "&quot;").replace("--", "- -"))


def _scattering_data(matrix: np.ndarray) -> str:
    """WINDOW's text layout: one row per outgoing patch, every value followed by ``", "``.

    The comma after the last value of each row matters: pywincalc's parser splits the
    whole text at one separator, the first of ``,``, ``;`` or a space that it finds, so
    without it a row's last and the next row's first value fuse into one token, and
    tab-separated text (what ``bsdf2klems`` writes) is read as a single number.
    """
    return "\n".join("".join(f"{v:.6e}, " for v in row) for row in np.clip(matrix, 0.0, None))


def klems_xml(bands: dict, basis: KlemsBasis = FULL, material: KlemsMaterial | None = None,
              comment: str = "") -> str:
    """The text of an LBNL BSDF XML file in the layout WINDOW writes (CGDB files).

    Parameters
    ----------
    bands : dict
        ``{band: {(side, face): matrix[o, i]}}``, band ``"visible"`` or ``"solar"``; or
        ``{(side, face): matrix}`` alone for one visible band.
    material : KlemsMaterial, optional
    comment : str
        The header comment (provenance).

    Layout: ``WindowElement`` / ``WindowElementType`` System / ``Optical`` / ``Layer`` with
    ``Material``, ``DataDefinition`` (``IncidentDataStructure`` Columns and the angle
    basis, each block ``Theta``, ``ThetaBounds``, ``nPhis``), then one ``WavelengthData``
    per band and block (visible first; Transmission Front, Transmission Back, Reflection
    Front, Reflection Back), each holding one ``WavelengthDataBlock`` whose
    ``ScatteringData`` rows end in a comma (:func:`_scattering_data`).
    """
    if bands and all(isinstance(k, tuple) for k in bands):
        bands = {"visible": bands}
    material = material or KlemsMaterial()
    rows = []
    for k, (centre, n_phi) in enumerate(zip(basis.polar_centre_deg, basis.n_phi)):
        rows.append(f"\t\t\t<AngleBasisBlock>\n\t\t\t\t<Theta>{centre:g}</Theta>\n"
                    f"\t\t\t\t<ThetaBounds>\n\t\t\t\t\t<LowerTheta>{basis.polar_bounds_deg[k]:g}</LowerTheta>\n"
                    f"\t\t\t\t\t<UpperTheta>{basis.polar_bounds_deg[k + 1]:g}</UpperTheta>\n"
                    f"\t\t\t\t</ThetaBounds>\n\t\t\t\t<nPhis>{n_phi}</nPhis>\n\t\t\t</AngleBasisBlock>\n")
    blocks = []
    for band in sorted(bands, key=lambda b: list(BANDS).index(b) if b in BANDS else len(BANDS)):
        if band not in BANDS:
            raise ValueError(f"unknown band {band!r}; WINDOW files hold {', '.join(BANDS)}")
        label, source, detector = BANDS[band]
        for key in (("T", "front"), ("T", "back"), ("R", "front"), ("R", "back")):
            if key not in bands[band]:
                continue
            matrix = np.asarray(bands[band][key], dtype=float)
            if matrix.shape != (basis.size, basis.size):
                raise ValueError(f"{band} {key}: a {basis.size} × {basis.size} matrix is needed, got {matrix.shape}")
            blocks.append(
                "\t<WavelengthData>\n\t<LayerNumber>System</LayerNumber>\n"
                f"\t<Wavelength unit=\"Integral\">{label}</Wavelength>\n"
                f"\t<SourceSpectrum>{source}</SourceSpectrum>\n\t<DetectorSpectrum>{detector}</DetectorSpectrum>\n"
                "\t<WavelengthDataBlock>\n"
                f"\t\t<WavelengthDataDirection>{_BLOCK_NAMES[key]}</WavelengthDataDirection>\n"
                f"\t\t<ColumnAngleBasis>{basis.name}</ColumnAngleBasis>\n"
                f"\t\t<RowAngleBasis>{basis.name}</RowAngleBasis>\n"
                f"\t\t<ScatteringDataType>{'BTDF' if key[0] == 'T' else 'BRDF'}</ScatteringDataType>\n"
                f"\t\t<ScatteringData>\n{_scattering_data(matrix)}\n\t\t</ScatteringData>\n"
                "\t</WavelengthDataBlock>\n\t</WavelengthData>\n")
    return ("<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n"
            f"<!-- {_xml_escape(comment)} -->\n"
            f"<WindowElement xmlns=\"{NAMESPACE}\" xmlns:xsi=\"http://www.w3.org/2001/XMLSchema-instance\" "
            f"xsi:schemaLocation=\"{NAMESPACE} BSDF-v1.4.xsd\">\n"
            "\t<WindowElementType>System</WindowElementType>\n\t<Optical>\n\t\t<Layer>\n"
            f"{material.xml()}"
            "\t\t<DataDefinition>\n\t\t\t<IncidentDataStructure>Columns</IncidentDataStructure>\n"
            f"\t\t\t<AngleBasis>\n\t\t\t<AngleBasisName>{basis.name}</AngleBasisName>\n{''.join(rows)}"
            "\t\t</AngleBasis>\n\t</DataDefinition>\n"
            f"{''.join(blocks)}</Layer>\n</Optical>\n</WindowElement>\n")


def cap_energy(transmission, reflection, ballistic=None, basis: KlemsBasis = FULL) -> tuple:
    """Scale the scattered parts of the columns whose T + R exceeds 1 down to T + R = 1.

    A fit describes the sweep's incidence range; a Klems file needs every incident
    patch, and a model extrapolated to grazing light can send out more than arrives.
    Where Σ_o (T + R)[o, i] Λ_o > 1, the scattered transmission and the reflection of
    column i are scaled by one factor so that it is 1 (the ballistic part, a property of
    the tile, is kept).

    Parameters
    ----------
    transmission, reflection : (n, n) float or None
        One face's blocks, ``matrix[o, i]``.
    ballistic : (n,) float, optional
        The ballistic power in each column's diagonal.

    Returns
    -------
    transmission, reflection, excess : the capped blocks and the largest T + R − 1 found (≤ 0: none).
    """
    lam = basis.projected_solid_angle
    tb = np.zeros(basis.size) if ballistic is None else np.asarray(ballistic, dtype=float)
    total = lam @ transmission + (lam @ reflection if reflection is not None else 0.0)
    excess = float(np.max(total - 1.0))
    if excess <= 0:
        return transmission, reflection, excess
    scale = np.where(total > 1.0, (1.0 - tb) / np.maximum(total - tb, 1e-300), 1.0)
    direct = np.diag(tb / lam)
    transmission = (transmission - direct) * scale[None, :] + direct
    if reflection is not None:
        reflection = reflection * scale[None, :]
    return transmission, reflection, excess


def model_matrices(model, params, *, reflection=None, reflection_back=None, transmission_back=None,
                   ballistic=None, basis: KlemsBasis = FULL, quadrature: tuple[int, int] = (4, 4),
                   incident_quadrature: tuple[int, int] = (4, 4), excess: dict | None = None) -> dict:
    """The blocks of one band: ``{(side, face): matrix[o, i]}`` (see :func:`write_klems`).

    Each face's columns are capped at T + R = 1 (:func:`cap_energy`); ``excess``, when
    given, receives the largest excess found per face before capping.
    """
    options = dict(basis=basis, quadrature=quadrature, incident_quadrature=incident_quadrature)
    star = basis.patch_index(basis.polar_deg, basis.phi_deg + 180.0)
    tb_front = None if ballistic is None else np.clip(np.asarray(ballistic, dtype=float), 0.0, 1.0)
    # the same straight line crossed the other way: back patch i is front patch i*
    tb_back = None if tb_front is None else tb_front[star]
    r_front = model_matrix(*reflection, "R", "front", **options) if reflection is not None else None
    r_back = (model_matrix(*(reflection_back or reflection), "R", "back", **options)
              if reflection is not None else None)
    front = model_matrix(model, params, "T", "front", **options)
    if tb_front is not None:
        front = front + ballistic_diagonal(tb_front, basis)
    front, r_front, excess_front = cap_energy(front, r_front, tb_front, basis)
    if transmission_back is not None:
        back = model_matrix(*transmission_back, "T", "back", **options)
        if tb_back is not None:
            back = back + ballistic_diagonal(tb_back, basis)
    else:
        back = reciprocal_back(front, basis)
    back, r_back, excess_back = cap_energy(back, r_back, tb_back, basis)
    if excess is not None:
        excess.update(front=excess_front, back=excess_back)
    matrices = {("T", "front"): front, ("T", "back"): back}
    if reflection is not None:
        matrices[("R", "front")] = r_front
        matrices[("R", "back")] = r_back
    return matrices


def write_klems(path, model, params, *, reflection=None, reflection_back=None, transmission_back=None,
                ballistic=None, solar=None, material: KlemsMaterial | None = None, name: str | None = None,
                manufacturer: str | None = None, comment: str = "", quadrature: tuple[int, int] = (4, 4),
                incident_quadrature: tuple[int, int] = (4, 4)) -> KlemsBSDF:
    """Write a fitted model as an LBNL BSDF XML file (Klems full basis, patch-averaged, WINDOW layout).

    Blocks written, per band: Transmission Front from ``(model, params)`` plus the
    ``ballistic`` diagonal; Transmission Back from ``transmission_back`` (a ``(model,
    params)`` fitted to a back block, turned-over frame, plus the same ballistic part) or
    else by reciprocity from the front (:func:`reciprocal_back`); Reflection Front from
    ``reflection`` and Reflection Back from ``reflection_back`` (or, when only
    ``reflection`` is given, the same reflection for both faces). Without ``reflection``
    the file holds transmission only (Radiance reads it; pywincalc and WINDOW need all
    four blocks in both bands).

    Bands: the visible band is the model as given. ``solar`` is ``None`` for a grey
    model (the simulation's yarn optics are one albedo, one σ_t, one g for every
    wavelength): the solar band is then the same matrices. Otherwise a dict of the same
    keyword arguments (``model``, ``params``, ``reflection``, …, ``ballistic``) for
    fits of a solar-band simulation; what it leaves out is taken from the visible band.

    Every column (incident patch) is capped at T + R = 1 (:func:`cap_energy`): a model
    extrapolated beyond the sweep's light directions may exceed it at grazing incidence.

    Parameters
    ----------
    ballistic : (n,) float, optional
        T_b averaged over each front-incident patch (:func:`patch_average`): the
        unscattered light, which a fit to the scattered part of a sweep leaves out.
    material : KlemsMaterial, optional
        ``name`` and ``manufacturer`` override its fields.

    Returns
    -------
    KlemsBSDF
        Every block as written (``blocks[(side, face, band)]``); ``meta["energy_excess"]``
        holds ``{band: {face: largest T + R − 1 before capping}}``. The file is written
        whole or not at all.
    """
    from weave.atomic import write_text

    material = dataclasses.replace(material or KlemsMaterial(),
                                   **{k: v for k, v in (("name", name), ("manufacturer", manufacturer)) if v})
    options = dict(quadrature=quadrature, incident_quadrature=incident_quadrature)
    visible_spec = dict(model=model, params=params, reflection=reflection, reflection_back=reflection_back,
                        transmission_back=transmission_back, ballistic=ballistic)
    excess = {"visible": {}, "solar": {}}
    bands = {"visible": model_matrices(**visible_spec, **options, excess=excess["visible"])}
    if solar is not None:
        unknown = set(solar) - set(visible_spec)
        if unknown:
            raise ValueError(f"solar takes {', '.join(visible_spec)}, not {', '.join(sorted(unknown))}")
        bands["solar"] = model_matrices(**{**visible_spec, **solar}, **options, excess=excess["solar"])
    else:
        excess["solar"] = excess["visible"]
        bands["solar"] = {key: matrix.copy() for key, matrix in bands["visible"].items()}
    write_text(path, klems_xml(bands, FULL, material, comment))
    blocks = {(side, face, band): matrix for band, matrices in bands.items() for (side, face), matrix in matrices.items()}
    meta = {"Thickness": f"{material.thickness_mm:g}", "energy_excess": excess}
    if material.openness is not None:
        meta["PermeabilityFactor"] = f"{material.openness:g}"
    return KlemsBSDF(FULL, blocks, material.name, material.manufacturer, str(path), meta)
