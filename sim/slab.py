"""The validation case: the same tracer on a homogeneous, laterally infinite slab.

The slab is a single box medium, index-matched (n = 1 inside and out), wrapped
periodically in x and y: the box's side faces are the tile-edge caps that the scene
drops. Its top face lies at z = 0 and it reaches down to z = −thickness.

Float32 and optical depth. A walk is only as good as float32 lets it move: a free
path must be long against the resolution of the coordinates where the photon is, and
long against the offset a ray is pushed off a surface it crosses (a few ulps of the
tile's coordinates, :class:`sim.periodic_geometry.PeriodicGeometry`). A slab of
fixed thickness with σ_t = τ / thickness breaks both at large τ (free paths of
1e-9 mm next to coordinates of 1 mm at τ = 1e9: the photons never move and die at
the collision bound). So the *thickness* carries τ and σ_t stays O(1):
:func:`slab_thickness` is 1 mm for τ <= 1 (σ_t = τ) and the power of two at or above
τ beyond (σ_t = τ / thickness in (0.5, 1] per mm). With the top at z = 0 the
coordinates are fine where the photons are (reflection happens within a few transport
lengths of the top), however deep the slab; a semi-infinite slab is simply a very
thick one. Each thickness is its own geometry (cached per variant; the kernels
compile once per thickness), the medium table changes between calls.

The walks are bounded (:data:`sim.tracer.MAX_COLLISIONS` by default): the weight cut
there is reported (``truncated``) and checked by :func:`sim.truncation.check_truncated`
(a warning above 1e-4, an error above 1e-2): in a deep slab of albedo near 1 the
walks are long, and a cut walk is booked as absorbed.

Angles here are polar angles from the slab normal (the convention of
adding–doubling), not elevations from the sample plane: ``incidence_deg = 0`` is normal incidence.
"""

from __future__ import annotations

import math

import numpy as np
import trimesh

from sim.ballistic import ballistic_transmittance
from sim.optics import YarnOptics
from sim.scene import build_scene
from sim.tracer import MAX_COLLISIONS, trace
from sim.truncation import check_truncated
from sim.variant import set_variant
from weave.errors import InputError
from weave.tile import Tile, Yarn

#: Thinnest slab, mm: optical depths up to 1 keep this thickness (σ_t = optical depth / thickness).
THICKNESS_MM = 1.0
#: Lateral period of the wrapped box, mm (the slab is homogeneous: any period is exact; this one
#: keeps wraps few at moderate depths).
PERIOD_MM = 4.0

_SCENES: dict = {}


def slab_thickness(optical_depth: float) -> float:
    """Thickness of the slab of normal optical depth τ, mm: 1 for τ <= 1, else the power of two >= τ.

    σ_t = τ / thickness then lies in [0, 1] per mm: free paths of about a millimetre, long
    against float32's resolution near the top face at z = 0 (module docstring).
    """
    if optical_depth <= 1.0:
        return THICKNESS_MM
    return float(2.0 ** math.ceil(math.log2(optical_depth)))


def slab_tile(thickness_mm: float = THICKNESS_MM) -> Tile:
    """The slab as a one-yarn tile: a box from z = −thickness to 0 whose side faces are tile-edge caps."""
    box = trimesh.creation.box(extents=(PERIOD_MM, PERIOD_MM, thickness_mm))
    box.apply_translation((PERIOD_MM / 2, PERIOD_MM / 2, -thickness_mm / 2))
    box.vertices[:, 2] = np.where(box.vertices[:, 2] > -thickness_mm / 2, 0.0, -thickness_mm)  # exact faces
    caps = np.flatnonzero(np.abs(box.face_normals[:, 2]) < 0.5)
    return Tile(yarns=[Yarn(mesh=box, system="weft", thread=0, cap_faces=caps)],
                period=np.array([PERIOD_MM, PERIOD_MM]), z_range=np.array([-thickness_mm, 0.0]),
                interlacement=np.ones((1, 1), dtype=bool))


def slab_scene(optics: YarnOptics, variant: str | None = None, thickness_mm: float = THICKNESS_MM):
    """The slab's :class:`~sim.scene.TracerScene` with ``optics`` (geometry cached per variant and thickness)."""
    mi = set_variant(variant)
    key = (mi.variant(), float(thickness_mm))
    if key not in _SCENES:
        _SCENES[key] = build_scene(slab_tile(thickness_mm), {"weft": optics})
    return _SCENES[key].with_optics({"weft": optics})


def incidence_light(incidence_deg: float) -> np.ndarray:
    """(1, 3) unit vector towards a light at polar angle ``incidence_deg`` from the normal, azimuth 0."""
    incidence = math.radians(incidence_deg)
    return np.array([[math.sin(incidence), 0.0, math.cos(incidence)]])


def _camera_ring(polar_deg, n_azimuth: int, back: bool) -> np.ndarray:
    """(len(polar) * n_azimuth, 3) unit vectors at the given polar angles, azimuths evenly spread."""
    polar = np.radians(np.repeat(np.asarray(polar_deg, dtype=float), n_azimuth))
    azimuth = np.tile(2 * np.pi * (np.arange(n_azimuth) + 0.5) / n_azimuth, len(polar_deg))
    z = np.cos(polar) * (-1.0 if back else 1.0)
    return np.stack([np.sin(polar) * np.cos(azimuth), np.sin(polar) * np.sin(azimuth), z], axis=1)


def run_slab(optical_depth: float, albedo: float, g: float, incidence_deg: float, photons: int = 100_000,
             seed: int = 0, variant: str | None = None, camera_polar_deg=None, n_azimuth: int = 8,
             estimator: str = "nee", absorption: str = "weight", max_collisions: int = MAX_COLLISIONS) -> dict:
    """Reflectance, transmittance and absorptance of a homogeneous slab.

    Parameters
    ----------
    optical_depth : float
        Normal optical depth τ >= 0 (σ_t × thickness).
    albedo, g : float
        Single-scattering albedo in [0, 1] and HG asymmetry in (-1, 1).
    incidence_deg : float
        Polar angle of incidence from the normal, degrees, in [0, 90).
    photons : int
        Photons traced.
    seed : int
        Random seed.
    variant : str, optional
        Mitsuba variant (default: :func:`sim.variant.set_variant`'s).
    camera_polar_deg : sequence of float, optional
        Polar angles (degrees, in [0, 90)) at which to estimate the azimuth-averaged
        scattered radiance factors ``f_R`` and ``f_T`` (sr⁻¹), each averaged over
        ``n_azimuth`` camera azimuths.
    n_azimuth : int
        Camera azimuths per polar angle.
    estimator, absorption : str
        Passed to :func:`sim.tracer.trace`.
    max_collisions : int
        Bound on collisions per photon (:func:`sim.tracer.trace`); the weight cut there is
        ``truncated``.

    Returns
    -------
    dict
        ``R``, ``T`` (total: scattered + ballistic), ``T_scattered``, ``T_b``
        (exact, exp(−τ / cos(incidence)) up to float32), ``T_b_sampled``, ``A``,
        ``R_stderr``, ``T_stderr``, ``A_stderr``, ``truncated`` (weight cut at
        ``max_collisions``, part of A), ``max_collisions``, ``thickness_mm`` and
        ``sigma_t_per_mm`` (the slab traced), ``photons``, ``segments``, ``seconds`` and,
        with ``camera_polar_deg``, ``camera_polar_deg``, ``f_R``, ``f_T``,
        ``f_R_stderr``, ``f_T_stderr`` (lists; the stderr of an azimuth average is
        bounded conservatively by the mean of the per-azimuth errors).

    Raises
    ------
    InputError
        A value out of range, or more than 1e-2 of the weight cut at ``max_collisions``
        (:func:`sim.truncation.check_truncated`; above 1e-4 it is a warning).
    """
    if not (math.isfinite(optical_depth) and optical_depth >= 0):
        raise InputError(f"optical depth must be finite and >= 0, got {optical_depth}", section="--optical-depth")
    if not 0.0 <= incidence_deg < 90.0:
        raise InputError(f"incidence must lie in [0, 90) degrees from the normal, got {incidence_deg}",
                         section="--incidence")
    if int(photons) < 2:
        raise InputError(f"photons must be >= 2, got {photons}", section="--photons")
    thickness = slab_thickness(optical_depth)
    optics = YarnOptics(sigma_t_per_mm=optical_depth / thickness, albedo=albedo, g=g)
    scene = slab_scene(optics, variant, thickness)
    light = incidence_light(incidence_deg)
    polar = np.asarray([] if camera_polar_deg is None else camera_polar_deg, dtype=float)
    if np.any((polar < 0) | (polar >= 90)):
        raise InputError("camera polar angles must lie in [0, 90) degrees", section="camera_polar_deg")
    if len(polar):
        cams = np.concatenate([_camera_ring(polar, n_azimuth, back=False), _camera_ring(polar, n_azimuth, back=True)])
    else:
        cams = np.array([[0.0, 0.0, -1.0]])
    # every camera at every collision: the validation case keeps the plain estimator
    tally = trace(scene, light, cams, int(photons), int(seed), estimator=estimator, absorption=absorption,
                  max_collisions=max_collisions, nee_cameras=None)
    t_ballistic = float(ballistic_transmittance(scene, light, rays_per_light=16)[0])
    out = {
        "optical_depth": float(optical_depth), "albedo": float(albedo), "g": float(g),
        "incidence_deg": float(incidence_deg),
        "R": float(tally.R[0]), "T": float(tally.T[0]) + t_ballistic, "T_scattered": float(tally.T[0]),
        "T_b": t_ballistic, "T_b_sampled": float(tally.t_ballistic_sampled[0]), "A": float(tally.A[0]),
        "R_stderr": float(tally.R_stderr[0]), "T_stderr": float(tally.T_stderr[0]),
        "A_stderr": float(tally.A_stderr[0]),
        "truncated": float(tally.truncated[0]), "max_collisions": int(max_collisions),
        "thickness_mm": float(thickness), "sigma_t_per_mm": float(optics.sigma_t_per_mm),
        "photons": int(photons), "seed": int(seed), "segments": int(tally.segments), "seconds": float(tally.seconds),
    }
    if len(polar):
        f = tally.f_scattered[0].reshape(2, len(polar), n_azimuth)
        e = tally.f_stderr[0].reshape(2, len(polar), n_azimuth)
        out.update({"camera_polar_deg": polar.tolist(),
                    "f_R": f[0].mean(axis=1).tolist(), "f_T": f[1].mean(axis=1).tolist(),
                    "f_R_stderr": e[0].mean(axis=1).tolist(), "f_T_stderr": e[1].mean(axis=1).tolist()})
    check_truncated(out["truncated"], what=f"the slab (optical depth {optical_depth:g}, albedo {albedo:g})",
                    remedy=f"raise --max-collisions (now {int(max_collisions)}), or lower the albedo or the "
                           "optical depth",
                    section="--max-collisions")
    return out
