"""LBNL BSDF XML files (WINDOW format, Klems basis): read every block, map it to SPEC.md's frame.

File layout
-----------
``WindowElement/Optical/Layer`` holds a ``DataDefinition/AngleBasis`` (the Klems basis,
:mod:`fit.klems_basis`) and one ``WavelengthData`` per block, each naming its
``Wavelength`` (``Visible``, ``Solar``, …) and a ``WavelengthDataBlock`` whose
``WavelengthDataDirection`` is ``Transmission Front``, ``Transmission Back``,
``Reflection Front`` or ``Reflection Back`` and whose ``ScatteringData`` is an n × n
matrix of BSDF values in sr⁻¹ (SPEC.md's f; files label reflection ``BTDF`` too, so the
direction, not the label, says which it is). With ``IncidentDataStructure`` =
``Columns`` each text row is one outgoing patch and each column one incident patch:
``matrix[o, i]``, columns = incident patch. ``Rows`` stores the transpose; both are read
into ``matrix[o, i]``.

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

SPEC.md's frame has the front at +z. The sample frame is R turned half a turn about its
x axis, ``(x, y, z)_SPEC = (x, −y, −z)_R``: a proper rotation, so the handedness of a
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

import re
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from fit.sweep_data import SweepData
from fit.klems_basis import FULL, FULL_NAME, KlemsBasis
from weave.errors import InputError
from weave.frame import angles

SIDES = {"Transmission": "T", "Reflection": "R"}
FACES = ("front", "back")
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
    """Klems angles -> unit vectors in SPEC.md's frame.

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
    polar = np.degrees(np.arccos(np.clip(np.abs(r[..., 2]), 0.0, 1.0)))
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


# ---------------------------------------------------------------------------------------
# A block as a sweep
# ---------------------------------------------------------------------------------------
def read_klems_sweep(path, side: str = "T", face: str = "front", wavelength: str = "visible",
                     incidence_max_deg: float | None = None, averaging: str = "patch",
                     quadrature: tuple[int, int] = (3, 3),
                     incident_quadrature: tuple[int, int] = (2, 2)) -> SweepData:
    """One block of a Klems file as :class:`~fit.sweep_data.SweepData` in SPEC.md's frame.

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
        ``model.evaluate(params, incident (n, 3), outgoing (n, 3))`` with the light on +z.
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
    out_flat = np.tile(outgoing.reshape(-1, 3), (p, 1))
    weights = iw[:, :, None, None] * ow[None, None, :, :]                # (n_in, p, n_out, q)
    matrix = np.empty((n, n))
    for i in range(n):  # one incident patch at a time keeps memory at n·p·q points
        f = model.evaluate(params, np.repeat(incident[i], n * q, axis=0), out_flat)
        matrix[:, i] = np.einsum("pnq,pnq->n", weights[i], f.reshape(p, n, q))
    # energy closure on the diagonal (see above)
    total = (model.hemispherical(params, incident.reshape(-1, 3), warn=False).reshape(n, p) * iw).sum(axis=1)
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


def _xml_escape(text: str) -> str:
    return (str(text).replace("&", "&amp;").replace("<", "&lt;").replace(">", "&gt;")
            .replace('"', "&quot;").replace("--", "- -"))


def klems_xml(matrices: dict, basis: KlemsBasis = FULL, name: str = "weave-sim", manufacturer: str = "weave-sim",
              wavelength: str = "Visible", comment: str = "") -> str:
    """The text of an LBNL BSDF XML file (WINDOW format) for ``{(side, face): matrix[o, i]}``."""
    rows = []
    for k, (centre, n_phi) in enumerate(zip(basis.polar_centre_deg, basis.n_phi)):
        rows.append(f"\t\t\t<AngleBasisBlock>\n\t\t\t\t<Theta>{centre:g}</Theta>\n\t\t\t\t<nPhis>{n_phi}</nPhis>\n"
                    f"\t\t\t\t<ThetaBounds>\n\t\t\t\t\t<LowerTheta>{basis.polar_bounds_deg[k]:g}</LowerTheta>\n"
                    f"\t\t\t\t\t<UpperTheta>{basis.polar_bounds_deg[k + 1]:g}</UpperTheta>\n"
                    "\t\t\t\t</ThetaBounds>\n\t\t\t</AngleBasisBlock>\n")
    blocks = []
    for key in (("T", "front"), ("T", "back"), ("R", "front"), ("R", "back")):
        if key not in matrices:
            continue
        matrix = np.asarray(matrices[key], dtype=float)
        data = "\n".join("\t".join(f"{v:.6e}" for v in row) for row in np.clip(matrix, 0.0, None))
        blocks.append(
            "\t<WavelengthData>\n\t\t<LayerNumber>System</LayerNumber>\n"
            f"\t\t<Wavelength unit=\"Integral\">{_xml_escape(wavelength)}</Wavelength>\n"
            "\t\t<SourceSpectrum>CIE Illuminant D65 1nm.ssp</SourceSpectrum>\n"
            "\t\t<DetectorSpectrum>ASTM E308 1931 Y.dsp</DetectorSpectrum>\n"
            "\t\t<WavelengthDataBlock>\n"
            f"\t\t\t<WavelengthDataDirection>{_BLOCK_NAMES[key]}</WavelengthDataDirection>\n"
            f"\t\t\t<ColumnAngleBasis>{basis.name}</ColumnAngleBasis>\n"
            f"\t\t\t<RowAngleBasis>{basis.name}</RowAngleBasis>\n"
            f"\t\t\t<ScatteringDataType>{'BTDF' if key[0] == 'T' else 'BRDF'}</ScatteringDataType>\n"
            f"\t\t\t<ScatteringData>\n{data}\n\t\t\t</ScatteringData>\n"
            "\t\t</WavelengthDataBlock>\n\t</WavelengthData>\n")
    return ("<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n"
            f"<!-- {_xml_escape(comment)} -->\n"
            f"<WindowElement xmlns=\"{NAMESPACE}\" xmlns:xsi=\"http://www.w3.org/2001/XMLSchema-instance\" "
            "xsi:schemaLocation=\"http://windows.lbl.gov/BSDF-v1.4.xsd\">\n"
            "<WindowElementType>System</WindowElementType>\n<FileType>BSDF</FileType>\n<Optical>\n<Layer>\n"
            f"\t<Material>\n\t\t<Name>{_xml_escape(name)}</Name>\n"
            f"\t\t<Manufacturer>{_xml_escape(manufacturer)}</Manufacturer>\n"
            "\t\t<Thickness unit=\"Millimeter\">0</Thickness>\n\t\t<DeviceType>Other</DeviceType>\n"
            "\t</Material>\n"
            "\t<DataDefinition>\n\t\t<IncidentDataStructure>Columns</IncidentDataStructure>\n"
            f"\t\t<AngleBasis>\n\t\t\t<AngleBasisName>{basis.name}</AngleBasisName>\n{''.join(rows)}"
            "\t\t</AngleBasis>\n\t</DataDefinition>\n"
            f"{''.join(blocks)}</Layer>\n</Optical>\n</WindowElement>\n")


def write_klems(path, model, params, *, reflection=None, reflection_back=None, transmission_back=None,
                name: str = "weave-sim", manufacturer: str = "weave-sim", wavelength: str = "Visible",
                comment: str = "", quadrature: tuple[int, int] = (4, 4),
                incident_quadrature: tuple[int, int] = (4, 4)) -> dict:
    """Write a fitted model as an LBNL BSDF XML file (Klems full basis, patch-averaged).

    Blocks written: Transmission Front from ``(model, params)``; Transmission Back from
    ``transmission_back`` (a ``(model, params)`` fitted to a back block, turned-over
    frame) or else by reciprocity from the front (:func:`reciprocal_back`); Reflection Front from
    ``reflection`` and Reflection Back from ``reflection_back`` (or, when only
    ``reflection`` is given, the same reflection for both faces). Without
    ``reflection`` the file holds transmission only.

    Returns
    -------
    dict
        ``{(side, face): matrix[o, i]}`` as written; the file is written whole or not at all.
    """
    from weave.atomic import write_text

    options = dict(quadrature=quadrature, incident_quadrature=incident_quadrature)
    matrices = {("T", "front"): model_matrix(model, params, "T", "front", **options)}
    if transmission_back is not None:
        matrices[("T", "back")] = model_matrix(*transmission_back, "T", "back", **options)
    else:
        matrices[("T", "back")] = reciprocal_back(matrices[("T", "front")])
    if reflection is not None:
        matrices[("R", "front")] = model_matrix(*reflection, "R", "front", **options)
        matrices[("R", "back")] = model_matrix(*(reflection_back or reflection), "R", "back", **options)
    write_text(path, klems_xml(matrices, FULL, name, manufacturer, wavelength, comment))
    return matrices
