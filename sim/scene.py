"""The tracer's scene: the yarn tile as one Mitsuba mesh plus per-face medium tables.

Periodicity
-----------
The tile-edge caps (:attr:`weave.tile.Yarn.cap_faces`) are dropped, so that yarns continue
seamlessly across tile edges, and the tracer keeps every ray origin inside the central tile
(positions are wrapped by modulo, never by a signed lateral distance). By default
(``replicas=1``) the scene holds that one tile: each ray segment ends at the tile's edge at
the latest and is continued from the opposite edge with its medium unchanged
(:mod:`sim.periodic_geometry`). That needs every yarn inside the tile's lateral bounds (the
cells of :mod:`weave.geometry` keep them there); a tile with a yarn reaching past an edge is
built with ``3 × 3`` copies instead. ``replicas=k`` (odd, >= 3) puts a ``k × k`` grid of
copies centred on the tile into the scene, as Mitsuba instances of one shape group
(``instanced=True``: one tile's memory and build time) or as one merged mesh, and segments
then end at the grid's edge.

One tile costs one tile's memory and build time where 3 × 3 merged copies cost nine; on
small tiles it traces a few per cent more segments (more edge crossings) and is still no
slower (a smaller BVH); the sweeps agree within their errors, not bit for bit (the extra
segments draw their own random numbers).

Medium lookup
-------------
The yarns form ONE Mitsuba mesh (one acceleration structure; with instances, the shape
group's). Each triangle carries the index of its yarn's medium
(:attr:`TracerScene.face_medium`) and its outward unit normal, looked up by the hit's
``prim_index`` (the face index within the mesh, instanced or not); a ray hitting a face with
``dot(d, n) > 0`` leaves that medium, with ``dot(d, n) < 0`` it enters it. Index
``TracerScene.empty`` (the last table entry, σ_t = 0) is the empty space between yarns.
Boundaries are index-matched (no refraction, no Fresnel reflection) unless the scene has a
coating (:class:`sim.optics.Coating`), whose thin film reflects part of the light reaching a yarn
surface (:mod:`sim.tracer`), or a surface (:class:`sim.optics.Surface`), a rough dielectric boundary that
reflects and refracts the light crossing it (:mod:`sim.dielectric`); the face normals are the surface
normals there.

Fuzz
----
A cloth with fibre fuzz (:class:`sim.optics.Fuzz`) gives that last entry the fuzz's medium, and
its z range reaches the fuzz height beyond the yarns on each face: the space between the yarns
and a layer over both faces are then one dilute medium. Everything that walks or casts rays
(:mod:`sim.periodic_geometry`) reads the scene's z range, so the layers need no faces of their own.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import NamedTuple

import numpy as np

from sim.optics import Coating, Fuzz, Surface, YarnOptics
from weave.errors import InputError
from weave.tile import Tile

#: Samples per crossing of a yarn's centreline slope (:attr:`TracerScene.slopes`), read by linear
#: interpolation where a fibre axis follows the crimp: a cosine ramp of length ℓ (at least a fifth
#: of the crossing pitch, :data:`weave.centerline.MIN_RAMP_FRACTION`) then has at least 12.8 samples,
#: and the interpolated slope is off by at most (π h / ℓ)² / 8 of its peak, h the spacing: 0.008
#: there, 1.2e-3 on ramps half a pitch long.
SLOPE_SAMPLES_PER_CROSSING = 64
#: Fewest slope samples over a tile length (a repeat of few crossings).
SLOPE_SAMPLES_MIN = 256
#: Quadrature steps per semi-axis of a helical yarn's section
#: (:meth:`sim.periodic_geometry.PeriodicGeometry.quadrature_depth`): where the fibres wind on helices
#: σ_t(ω, x) varies across the yarn, over its semi-axes, as well as along it.
HELIX_STEPS_PER_SEMI_AXIS = 16


class HelixTables(NamedTuple):
    """:attr:`TracerScene.fibre_helix`: per medium (M + 1,) and, for the sections, Float tables laid out as
    the crimp's slope table (the same offset and count per medium, s = i L / count)."""

    #: UInt32 flags: whether the medium's fibres wind on helices (:func:`sim.optics.helix_axis`)
    is_helix: object
    #: the section's centre (lateral coordinate, mm) and height (mm) at each sample
    centre: object
    height: object
    #: its lateral and vertical semi-axes at each sample, mm
    half_width: object
    half_height: object
    #: per medium: the section's power-ellipse exponent, the twist's cosine and sine
    exponent: object
    cos_twist: object
    sin_twist: object
    #: per medium: :data:`HELIX_STEPS_PER_SEMI_AXIS` over the smallest lateral and vertical semi-axis
    #: along the yarn, 1/mm (0 where there is no helix): the quadrature's steps across it
    across_steps: object
    up_steps: object


@dataclass(frozen=True)
class TracerScene:
    """Everything the Dr.Jit kernels need about a tile.

    Attributes
    ----------
    mi_scene : mitsuba.Scene
        The open yarn surfaces of the tile (and of its copies, module docstring).
    face_medium : mitsuba.UInt32, (F,)
        Medium index of each triangle.
    face_normal : mitsuba.Vector3f, (F,)
        Outward unit normal of each triangle.
    sigma_t, albedo, g : mitsuba.Float, (M + 1,)
        Medium tables (1/mm, -, -); entry ``M`` (= :attr:`empty`) is the empty gap (the fuzz's medium
        where there is :attr:`fuzz`). With
        colour channels, ``albedo`` is the largest channel's (the walk's reference weight).
    media : list of (str, int)
        ``(system, thread)`` of medium ``k``.
    period : (2,) float, mm
        Lateral tile period.
    z_range : (2,) float, mm
        Back and front faces of the cloth: the yarns' (the tile's), widened on both sides by the
        fuzz height where there is fuzz.
    replicas : int
        Odd number of tile copies per lateral axis in :attr:`mi_scene` (1: the tile alone).
    albedo_channels : tuple of mitsuba.Float, (M + 1,) each, or None
        Per colour channel (:data:`sim.colour.CHANNELS`) albedo tables: the tracer then carries
        one weight per channel on each walk (:func:`sim.tracer.trace`); None: one albedo.
    fuzz : sim.optics.Fuzz or None
        The fibre fuzz between and over the yarns (module docstring); None: empty gaps.
    coating : sim.optics.Coating or None
        The thin film over the yarns (module docstring); None: index-matched yarn surfaces.
    surface : sim.optics.Surface or None
        The yarns' rough dielectric surface (module docstring; never with a coating); None: index-matched.
    fibres : tuple or None
        Where a yarn medium is one of SGGX fibres (:class:`sim.optics.YarnOptics` ``fibre_model``),
        ``(is_fibre, axis, roughness)``: mitsuba.UInt32, Vector3f and Float tables (M + 1,) (1, the
        yarn's fibre axis, :func:`sim.optics.fibre_axis`, and its r; 0, +z and 1 for the others and the
        gap); None: every medium Henyey–Greenstein.
    slopes : tuple or None
        Per medium (yarn) ``(slope, samples)``: its centreline's slope dz/ds as a function of the
        position s along it (:attr:`weave.tile.Yarn.slope`; None: straight) and how many samples of it
        a crimped fibre axis reads over the tile length (:data:`SLOPE_SAMPLES_PER_CROSSING`).
    fibre_crimp : tuple or None
        Where an SGGX medium's axis follows the crimp (:class:`sim.optics.YarnOptics` ``fibre_crimp``),
        ``(is_crimped, warp, offset, count, slope, length)``: per medium (M + 1,) UInt32 flags, whether
        s is y (warp) rather than x, where its ``count`` slope samples at s = i L / count start in the
        flat Float table ``slope``, and Float L; the others one sample 0. A medium whose fibres wind on
        helices is flagged as well (its axis varies with the point: the same kernels), with its slope
        where it follows the crimp too, else zeros at the sections' samples. None: every fibre axis fixed.
    sections : tuple or None
        Per medium (yarn) ``(section, exponent)``: :attr:`weave.tile.Yarn.section` (None: not known) and
        :attr:`weave.tile.Yarn.section_exponent`, what fibres on helices read.
    fibre_helix : HelixTables or None
        Where an SGGX medium's fibres wind on helices about the centreline (:class:`sim.optics.YarnOptics`
        ``fibre_helix``): the sections sampled along each yarn and the twist. None: no helix.
    fibre_diffuse : mitsuba.Float or None
        Per medium (M + 1,) the fraction q of an SGGX medium's flakes that are diffuse
        (:class:`sim.optics.YarnOptics` ``fibre_diffuse``; 0 for the others and the gap). None where every
        q is 0: the kernels are then the specular flakes' alone, bit for bit.
    """

    mi_scene: object
    face_medium: object
    face_normal: object
    sigma_t: object
    albedo: object
    g: object
    media: list
    period: np.ndarray
    z_range: np.ndarray
    replicas: int
    albedo_channels: tuple | None = None
    fuzz: Fuzz | None = None
    coating: Coating | None = None
    surface: Surface | None = None
    fibres: tuple | None = None
    slopes: tuple | None = None
    fibre_crimp: tuple | None = None
    sections: tuple | None = None
    fibre_helix: HelixTables | None = None
    fibre_diffuse: object | None = None

    @property
    def empty(self) -> int:
        """Medium index of the empty space between yarns."""
        return len(self.media)

    @property
    def channels(self) -> int:
        """Colour channels the tracer tallies (1 without :attr:`albedo_channels`)."""
        return 1 if self.albedo_channels is None else len(self.albedo_channels)

    def with_optics(self, optics: dict, per_thread: dict | None = None,
                    channel_albedo: dict | None = None, fuzz: Fuzz | None = None,
                    coating: Coating | None = None, surface: Surface | None = None) -> "TracerScene":
        """The same geometry (and Mitsuba scene) with other media (``channel_albedo``, ``fuzz``, ``coating``
        and ``surface``: as in :func:`build_scene`; the z range follows the fuzz)."""
        fuzz = _checked_fuzz(fuzz)
        sigma_t, albedo, g = _medium_tables(self.media, optics, per_thread, fuzz)
        albedo, channels = _channel_tables(self.media, albedo, channel_albedo, fuzz)
        yarns = np.asarray(self.z_range, dtype=float) - _margins(self.fuzz)
        return replace(self, sigma_t=sigma_t, albedo=albedo, g=g, albedo_channels=channels, fuzz=fuzz,
                       z_range=yarns + _margins(fuzz), coating=_checked_coating(coating),
                       surface=_checked_surface(surface, coating),
                       fibres=_fibre_tables(self.media, optics, per_thread),
                       fibre_diffuse=_diffuse_table(self.media, optics, per_thread),
                       **_axis_tables(self.media, optics, per_thread, self.slopes, self.sections, self.period))


def _present(part, kind, name: str):
    """``part`` if it is a ``kind`` (:class:`Fuzz`, :class:`Coating`) that is present, None for None or
    an absent one (a fuzz of σ_t 0, a coating of index 1)."""
    if part is None:
        return None
    if not isinstance(part, kind):
        raise InputError(f"{name} must be a sim.optics.{kind.__name__}, got {type(part).__name__}", section="optics")
    return part if part.present else None


def _checked_fuzz(fuzz):
    """``fuzz`` if it is a :class:`Fuzz` with fuzz in it, None for None or a fuzz-free one."""
    return _present(fuzz, Fuzz, "fuzz")


def _checked_coating(coating):
    """``coating`` if it is a :class:`Coating` with a film (index > 1), None for None or index 1."""
    return _present(coating, Coating, "coating")


def _checked_surface(surface, coating):
    """``surface`` if it is a :class:`Surface` of index > 1, None for None or index 1; refused beside a
    coating (:func:`_checked_coating`): a yarn has one or the other."""
    surface = _present(surface, Surface, "surface")
    if surface is not None and _checked_coating(coating) is not None:
        raise InputError(f"a surface (index {surface.index:g}) and a coating (index {coating.index:g}): a yarn has "
                         "a thin coating or a refracting surface, not both", section="optics")
    return surface


def _margins(fuzz) -> np.ndarray:
    """What the fuzz (:func:`_checked_fuzz`'s) adds to the yarns' z range, (2,) mm: its layers."""
    height = 0.0 if fuzz is None else fuzz.height_mm
    return np.array([-height, height])


def _medium_tables(media, optics, per_thread, fuzz=None):
    """Dr.Jit tables (σ_t, albedo, g) of the media plus the empty entry (the fuzz's medium, if any)."""
    import mitsuba as mi

    per_thread = per_thread or {}
    rows = []
    for system, thread in media:
        o = per_thread.get((system, thread)) or optics.get(system)
        if o is None:
            raise InputError(f"no optical properties for the {system} yarns", section="optics")
        if not isinstance(o, YarnOptics):
            raise InputError(f"optics for {system} {thread} must be a YarnOptics, got {type(o).__name__}",
                             section="optics")
        rows.append((o.sigma_t_per_mm, o.albedo, o.g))
    rows.append((0.0, 0.0, 0.0) if fuzz is None else (fuzz.sigma_t_per_mm, fuzz.albedo, fuzz.g))  # the gap
    table = np.asarray(rows, dtype=np.float32)
    # Evaluated arrays (data, not literals baked into the kernel): new optics reuse compiled kernels.
    return tuple(mi.Float(np.ascontiguousarray(table[:, k])) for k in range(3))


def _fibre_tables(media, optics, per_thread):
    """:attr:`TracerScene.fibres` of the media (the gap last): None where none is SGGX fibres."""
    import mitsuba as mi

    from sim.optics import fibre_axis
    from sim.tracer import dirs_to_vector3f

    per_thread = per_thread or {}
    chosen = [per_thread.get(key) or optics.get(key[0]) for key in media]  # as _medium_tables checked them
    if not any(o.fibres for o in chosen):
        return None
    fibre = np.array([o.fibres for o in chosen] + [False])
    axis = np.array([fibre_axis(system, o.twist_deg) if o.fibres else (0.0, 0.0, 1.0)
                     for (system, _), o in zip(media, chosen)] + [(0.0, 0.0, 1.0)])
    roughness = np.array([o.fibre_roughness if o.fibres else 1.0 for o in chosen] + [1.0], dtype=np.float32)
    return mi.UInt32(fibre.astype(np.uint32)), dirs_to_vector3f(axis), mi.Float(roughness)


def _diffuse_table(media, optics, per_thread):
    """:attr:`TracerScene.fibre_diffuse` of the media (the gap last): None where no medium has diffuse flakes."""
    import mitsuba as mi

    per_thread = per_thread or {}
    chosen = [per_thread.get(key) or optics.get(key[0]) for key in media]  # as _medium_tables checked them
    q = np.array([o.fibre_diffuse if o.fibres else 0.0 for o in chosen] + [0.0], dtype=np.float32)
    return mi.Float(q) if np.any(q > 0) else None


def _axis_tables(media, optics, per_thread, slopes, sections, period) -> dict:
    """:attr:`TracerScene.fibre_crimp` and :attr:`TracerScene.fibre_helix` of the media (the gap last): None
    where no SGGX medium follows the crimp or winds on helices (the crimp's, where some winds on helices only)."""
    import mitsuba as mi

    per_thread = per_thread or {}
    chosen = [per_thread.get(key) or optics.get(key[0]) for key in media]  # as _medium_tables checked them
    if not any(o.crimped or o.helical for o in chosen):
        return {"fibre_crimp": None, "fibre_helix": None}
    crimped, warp, offset, count, tables, length = [], [], [], [], [], []
    helix = {field: [] for field in HelixTables._fields}
    for k, ((system, _), o) in enumerate(zip(media, chosen)):
        slope, samples = slopes[k] if slopes is not None else (None, 1)
        L = float(period[1] if system == "warp" else period[0])
        on = o.crimped and slope is not None
        n = samples if on or o.helical else 1
        grid = np.arange(n) * (L / n)
        table = np.asarray(slope(grid), dtype=float) if on else np.zeros(n)
        crimped.append(o.crimped or o.helical)
        warp.append(system == "warp")
        offset.append(sum(len(t) for t in tables))
        count.append(len(table))
        tables.append(table)
        length.append(L)
        _helix_rows(helix, system, o, sections[k] if sections is not None else (None, 2.0), grid)
    crimped.append(False)  # the gap
    warp.append(False)
    offset.append(sum(len(t) for t in tables))
    count.append(1)
    tables.append(np.zeros(1))
    length.append(float(period[0]))
    _helix_rows(helix, "gap", None, (None, 2.0), np.zeros(1))
    u32 = lambda v: mi.UInt32(np.asarray(v, dtype=np.uint32))  # noqa: E731
    f32 = lambda v: mi.Float(np.asarray(v, dtype=np.float32))  # noqa: E731
    crimp = (u32(crimped), u32(warp), u32(offset), u32(count), mi.Float(np.concatenate(tables).astype(np.float32)),
             mi.Float(np.asarray(length, dtype=np.float32)))
    if not any(o.helical for o in chosen):
        return {"fibre_crimp": crimp, "fibre_helix": None}
    flat = ("centre", "height", "half_width", "half_height")
    return {"fibre_crimp": crimp,
            "fibre_helix": HelixTables(is_helix=u32(helix["is_helix"]),
                                       **{f: f32(np.concatenate(helix[f]) if f in flat else helix[f])
                                          for f in HelixTables._fields if f != "is_helix"})}


def _helix_rows(helix: dict, system: str, o, section, grid) -> None:
    """Append one medium's rows to the :class:`HelixTables` lists ``helix``: its section ``(section, exponent)``
    sampled at ``grid`` where ``o`` winds on helices (refused where the section is not known), placeholders
    (a unit section about 0, no steps) for the others."""
    on = o is not None and o.helical
    if on and section[0] is None:
        raise InputError(f"a fibre helix needs the {system} yarns' sections, which this tile does not carry (a tile "
                         "built by weave.geometry does): set Fibre Helix = off", section="optics")
    centre, z, a, b = ((np.asarray(v, dtype=float) for v in section[0](grid)) if on
                       else (np.zeros(len(grid)), np.zeros(len(grid)), np.ones(len(grid)), np.ones(len(grid))))
    twist = np.radians(o.twist_deg) if on else 0.0
    for field, value in (("is_helix", on), ("centre", centre), ("height", z), ("half_width", a), ("half_height", b),
                         ("exponent", float(section[1]) if on else 2.0), ("cos_twist", np.cos(twist)),
                         ("sin_twist", np.sin(twist)),
                         ("across_steps", HELIX_STEPS_PER_SEMI_AXIS / np.min(a) if on else 0.0),
                         ("up_steps", HELIX_STEPS_PER_SEMI_AXIS / np.min(b) if on else 0.0)):
        helix[field].append(value)


def _sections(tile: Tile):
    """:attr:`TracerScene.sections` of the tile's yarns: each one's section function and exponent."""
    return tuple((getattr(y, "section", None), float(getattr(y, "section_exponent", 2.0))) for y in tile.yarns)


def _slopes(tile: Tile):
    """:attr:`TracerScene.slopes` of the tile's yarns: each one's slope function and samples."""
    picks, ends = np.asarray(tile.interlacement).shape
    return tuple((getattr(y, "slope", None),
                  max(SLOPE_SAMPLES_MIN, SLOPE_SAMPLES_PER_CROSSING * (picks if y.system == "warp" else ends)))
                 for y in tile.yarns)


def _channel_tables(media, albedo, channel_albedo, fuzz=None):
    """``(reference albedo table, per-channel tables or None)`` from ``channel_albedo``, a dict
    (system, thread) -> (K,) albedos (every medium needs one): the reference is their maximum.
    The fuzz (if any) has its one albedo in every channel (a grey haze)."""
    import mitsuba as mi

    if not channel_albedo:
        return albedo, None
    rows = []
    for key in media:
        a = channel_albedo.get(key)
        if a is None:
            raise InputError(f"no channel albedos for the {key[0]} thread {key[1]}", section="colour")
        rows.append(np.asarray(a, dtype=float))
    gap = np.zeros_like(rows[0]) if fuzz is None else np.full_like(rows[0], fuzz.albedo)
    table = np.asarray(rows + [gap], dtype=np.float32)  # the gap
    if table.ndim != 2 or not np.all((table >= 0) & (table <= 1)):
        raise InputError("channel albedos must be equal-length lists of numbers in [0, 1]", section="colour")
    reference = mi.Float(np.ascontiguousarray(table.max(axis=1)))
    return reference, tuple(mi.Float(np.ascontiguousarray(table[:, k])) for k in range(table.shape[1]))


def _open_replicated_mesh(tile: Tile, replicas: int):
    """Vertices, faces and per-face medium index of all open yarn copies."""
    lx, ly = (float(v) for v in tile.period)
    half = (replicas - 1) // 2
    shifts = np.array([(i * lx, j * ly, 0.0) for i in range(-half, half + 1) for j in range(-half, half + 1)])
    verts, faces, medium = [], [], []
    offset = 0
    for k, yarn in enumerate(tile.yarns):
        keep = np.ones(len(yarn.mesh.faces), dtype=bool)
        keep[np.asarray(yarn.cap_faces, dtype=np.int64)] = False
        f = np.asarray(yarn.mesh.faces, dtype=np.int64)[keep]
        v = np.asarray(yarn.mesh.vertices, dtype=np.float64)
        for s in shifts:  # a few copies per yarn; the triangles themselves are handled as arrays
            verts.append(v + s)
            faces.append(f + offset)
            medium.append(np.full(len(f), k, dtype=np.uint32))
            offset += len(v)
    return np.concatenate(verts), np.concatenate(faces), np.concatenate(medium)


def _reaches_past_edges(tile: Tile) -> bool:
    """Whether a yarn leaves the tile's lateral bounds, or reaches the edges across its length (a
    yarn filling the tile, as a slab does, has faces lying on the edges): a one-tile scene would
    miss the first and stop rays on the second's faces exactly where it wraps them."""
    lx, ly = (float(v) for v in tile.period)
    slack = 1e-9 * max(lx, ly)
    for yarn in tile.yarns:
        v = np.asarray(yarn.mesh.vertices)
        along, across = (1, 0) if yarn.system == "warp" else (0, 1)
        length, width = (ly, lx) if yarn.system == "warp" else (lx, ly)
        if v[:, along].min() < -slack or v[:, along].max() > length + slack:
            return True
        if v[:, across].min() <= slack or v[:, across].max() >= width - slack:
            return True
    return False


def build_scene(tile: Tile, optics: dict, per_thread: dict | None = None, replicas: int = 1,
                instanced: bool = True, channel_albedo: dict | None = None, fuzz: Fuzz | None = None,
                coating: Coating | None = None, surface: Surface | None = None) -> TracerScene:
    """Build the tracer scene of a periodic tile.

    Parameters
    ----------
    tile : weave.tile.Tile
        Closed, outward-oriented yarn meshes, caps on the tile edges listed in ``cap_faces``.
    optics : dict of str -> YarnOptics
        Media of the ``"warp"`` and ``"weft"`` systems.
    per_thread : dict of (str, int) -> YarnOptics, optional
        Overrides for single threads, keyed ``(system, thread)``.
    replicas : int
        Odd number of tile copies per lateral axis: 1 (default) the tile alone, rays wrapping at
        its edges (3 where a yarn reaches past an edge); >= 3 a grid of copies.
    instanced : bool
        With ``replicas >= 3``: the copies as Mitsuba instances of one shape group (default) or
        one merged mesh.
    channel_albedo : dict of (str, int) -> (K,) float, optional
        Per-channel albedos of every thread (colour: :func:`sim.colour.channel_albedos`); they
        replace the optics' albedo, and the tracer tallies K channels.
    fuzz : sim.optics.Fuzz, optional
        Fibre fuzz between the yarns and over both faces (module docstring); None or one with
        σ_t = 0: the gaps are empty and the z range is the tile's.
    coating : sim.optics.Coating, optional
        A thin film over the yarns that reflects part of the light at their surfaces (module
        docstring); None or index 1: index-matched surfaces.
    surface : sim.optics.Surface, optional
        The yarns' rough dielectric surface, reflecting and refracting (module docstring; refused with a
        coating); None or index 1: index-matched surfaces.

    Returns
    -------
    TracerScene

    Notes
    -----
    A Mitsuba variant must be set (:func:`sim.variant.set_variant`). Yarn surfaces
    may touch along lines or points but must not share faces (:mod:`sim.periodic_geometry`).
    """
    import mitsuba as mi

    from sim.tracer import dirs_to_vector3f  # loads Dr.Jit: only once a variant is set

    if replicas < 1 or replicas % 2 == 0:
        raise InputError(f"replicas must be an odd number >= 1, got {replicas}", section="scene")
    if not tile.yarns:
        raise InputError("the tile has no yarns", section="scene")
    period = np.asarray(tile.period, dtype=float)
    z_range = np.asarray(tile.z_range, dtype=float)
    if not (np.all(np.isfinite(period)) and np.all(period > 0)):
        raise InputError(f"tile period must be positive, got {period}", section="scene")
    if not z_range[1] > z_range[0]:
        raise InputError(f"tile z_range must be increasing, got {z_range}", section="scene")
    media = [(y.system, int(y.thread)) for y in tile.yarns]
    slopes = _slopes(tile)
    sections = _sections(tile)
    fuzz = _checked_fuzz(fuzz)
    sigma_t, albedo, g = _medium_tables(media, optics, per_thread, fuzz)
    albedo, albedo_channels = _channel_tables(media, albedo, channel_albedo, fuzz)

    if replicas == 1 and _reaches_past_edges(tile):
        replicas = 3
    copies = 1 if instanced else replicas
    verts, faces, face_medium = _open_replicated_mesh(tile, copies)
    normals = np.cross(verts[faces[:, 1]] - verts[faces[:, 0]], verts[faces[:, 2]] - verts[faces[:, 0]])
    area2 = np.linalg.norm(normals, axis=1)
    good = area2 > 0  # degenerate triangles are never hit; dropping them keeps the normals finite
    faces, face_medium, normals = faces[good], face_medium[good], normals[good] / area2[good, None]

    mesh = mi.Mesh("yarns", len(verts), len(faces))
    params = mi.traverse(mesh)
    params["vertex_positions"] = mi.Float(np.ravel(verts).astype(np.float32))
    params["faces"] = mi.UInt32(np.ravel(faces).astype(np.uint32))
    params.update()
    if instanced and replicas > 1:
        half = (replicas - 1) // 2
        lx, ly = (float(v) for v in period)
        spec = {"type": "scene", "tile": {"type": "shapegroup", "yarns": mesh}}
        for i in range(-half, half + 1):
            for j in range(-half, half + 1):
                spec[f"copy_{i + half}_{j + half}"] = {
                    "type": "instance", "tile": {"type": "ref", "id": "tile"},
                    "to_world": mi.ScalarTransform4f().translate([i * lx, j * ly, 0.0])}
        mi_scene = mi.load_dict(spec)
    else:
        mi_scene = mi.load_dict({"type": "scene", "yarns": mesh})
    face_normal = dirs_to_vector3f(normals)
    return TracerScene(mi_scene=mi_scene, face_medium=mi.UInt32(face_medium), face_normal=face_normal,
                       sigma_t=sigma_t, albedo=albedo, g=g, media=media, period=period,
                       z_range=z_range + _margins(fuzz), replicas=replicas,
                       albedo_channels=albedo_channels, fuzz=fuzz, coating=_checked_coating(coating),
                       surface=_checked_surface(surface, coating),
                       fibres=_fibre_tables(media, optics, per_thread), slopes=slopes, sections=sections,
                       fibre_diffuse=_diffuse_table(media, optics, per_thread),
                       **_axis_tables(media, optics, per_thread, slopes, sections, period))
