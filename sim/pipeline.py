"""A draft's sweep in one call: WIF -> draft -> yarn tile -> tracer scene -> sweep with its sidecar record.

:func:`simulate_draft` is what ``weave-sim simulate`` runs; scripts, notebooks, the benchmarks
and the tests call it the same way.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import time
import warnings
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from sim.budget import DEFAULT_MEMORY_BUDGET_GB
from sim.budget import check_draft, tile_limits
from sim.colour import CHANNELS, COLOUR_METHOD, tile_channel_albedos
from sim.optics import (YarnOptics, coating_from_settings, fuzz_from_settings, optics_from_settings,
                        surface_from_settings)
from sim.presets import Preset, load_preset
from sim.sweep import SweepInterrupted, SweepOptions, SweepResult, resumable_state, simulate_sweep, sweep_settings
from sim.sweepfile import FABRIC_COVER, FABRIC_OPTICAL_DEPTH, SIDECAR_COLOUR, SIDECAR_FABRIC
from weave.analysis import cover_factor
from weave.defaults import DefaultWarning, describe_defaults
from weave.draft import Draft
from weave.errors import InputError
from weave.last_build import LastBuild, digest
from weave.private_settings import WeaveSimSettings, override, settings
from weave.tile import Tile
from weave.turnover import check_face, turned_over
from weave.wif import read_wif
from weave.yarn_schema import quantity, yarn_record

SYSTEMS = ("warp", "weft")
#: The last fabric's tile and tracer scene, keyed by the tile's inputs, the yarn optics and the
#: variant: inside :func:`weave.last_build.reusing`, ``weave-sim run``'s simulate stage and its
#: Klems export build them once.
_LAST_SCENE = LastBuild()
OPTICS_FIELDS = tuple(f.name for f in dataclasses.fields(YarnOptics))


def simulate_draft(draft_or_path, options: SweepOptions | None = None, *, preset="ogm3",
                   optics: Mapping | None = None, variant: str | None = None, resume_from=None,
                   max_memory_gb: float | None = DEFAULT_MEMORY_BUDGET_GB, tolerance_mm: float | None = None,
                   **sweep) -> SweepResult:
    """Simulate the virtual gonioreflectometer's sweep of a weaving draft.

    Parameters
    ----------
    draft_or_path : weave.draft.Draft, str, Path or PreparedFabric
        The draft, the WIF file to read it from, or a fabric already prepared by
        :func:`prepare_fabric` (its optics and variant are used; ``optics`` and ``variant``
        must then be None).
    options : sim.sweep.SweepOptions, optional
        Side, budget (``rel_error`` or ``photons``), seed, batches, instrument, time limit, progress
        bar, light sharing. Its fields may also be given as keywords (``**sweep``: ``side="both",
        rel_error=0.03, seed=2``, ...), which win over ``options``; default ``SweepOptions()``
        (transmission, median relative error 0.02, seed 0, 600 s at most, no progress bar).
    preset : str, Path or sim.presets.Preset
        The sweep layout: a built-in name (``"ogm3"``, docs/formats.md), a preset JSON file or a
        loaded preset.
    optics : mapping, optional
        Overrides of the yarns' optics per yarn system (:func:`prepare_fabric`).
    variant : str, optional
        Mitsuba variant (``llvm_ad_mono`` by default, or ``$WEAVE_SIM_VARIANT``; the
        ``cuda_ad_*`` twins on a GPU).
    resume_from : str, Path, SweepResult or sim.sweep.SweepState, optional
        Continue an incomplete sweep (its CSV, with the ``.resume.npz`` beside it, or the result
        or state itself) traced with this draft and these options but for the budget and time
        limit (else InputError), to the numbers of an uninterrupted run, bit for bit.
    max_memory_gb, tolerance_mm : float, optional
        The memory budget and the mesh tolerance (:func:`prepare_fabric`; not used with a
        prepared fabric).

    Returns
    -------
    SweepResult
        The sweep; ``meta`` holds the fabric's sidecar record (:meth:`PreparedFabric.sidecar_record`),
        ``timings`` the seconds of each stage (``start``, ``read``, ``geometry``, ``scene``, then the
        sweep's own). Write it with :meth:`SweepResult.write`.

    Raises
    ------
    InputError
        An unreadable draft, a bad override, budget, preset or variant, a resume that does not
        match (checked before any tracing); a run whose estimated time exceeds ``max_seconds``
        (:class:`sim.sweep.BudgetExceeded`, after its first batches).
    sim.sweep.SweepInterrupted
        Ctrl-C after the first batch: its ``result`` is the incomplete sweep so far (with the
        fabric's record), ready to :meth:`~SweepResult.write` and to resume.

    Examples
    --------
    >>> from sim import simulate_draft                                    # doctest: +SKIP
    >>> sweep = simulate_draft("wif_samples/plain.wif", rel_error=0.05)    # doctest: +SKIP
    >>> sweep.write("out/plain.csv")                                      # doctest: +SKIP
    """
    options = dataclasses.replace(options, **sweep) if options is not None else SweepOptions(**sweep)
    layout = preset if isinstance(preset, Preset) else load_preset(preset)
    if resume_from is not None:  # the settings now (before the tile is built), the fabric in simulate_sweep
        n_planned, _, settings_now = sweep_settings(layout, options)
        resumable_state(resume_from, settings_now, n_planned=n_planned, photons=options.photons)
    if isinstance(draft_or_path, PreparedFabric):
        if optics is not None or variant is not None:
            raise InputError("a prepared fabric has its optics and variant already: give neither", section="optics")
        if draft_or_path.face != options.face:
            raise InputError(f"the prepared fabric is its {draft_or_path.face} face, the sweep asks for the "
                             f"{options.face}: prepare it with face={options.face!r}", section="--face")
        fabric = draft_or_path
    else:
        fabric = prepare_fabric(draft_or_path, optics=optics, variant=variant, max_memory_gb=max_memory_gb,
                                tolerance_mm=tolerance_mm, face=options.face)
    try:
        result = simulate_sweep(fabric.scene, layout, options, resume_from=resume_from,
                                fabric_id=fabric.fingerprint())  # simulate_sweep checks it against the state's
    except SweepInterrupted as exc:
        raise SweepInterrupted(fabric.described(exc.result)) from None
    return fabric.described(result)


@dataclass(frozen=True)
class PreparedFabric:
    """A draft made ready for tracing: its settings, the yarns' optics, the tile and the scene.

    Attributes
    ----------
    draft : weave.draft.Draft
    settings : weave.private_settings.WeaveSimSettings
        The ``[PRIVATE WEAVE-SIM]`` settings with the optics overrides applied.
    optics : dict ``{"warp": YarnOptics, "weft": YarnOptics}``
    tile : weave.tile.Tile
        The periodic yarn tile (lengths in mm).
    scene : sim.scene.TracerScene
    variant : str
        The Mitsuba variant the scene was built in.
    timings : dict of str -> float, seconds
        ``start`` (Mitsuba), ``read`` (draft and settings), ``geometry`` (tile), ``scene``.
    defaults : dict
        What the draft left unsaid and was assumed (:func:`weave.defaults.describe_defaults`);
        the sidecar's ``fabric.defaults``.
    reused : bool
        The tile and scene are those of the previous call with the same inputs (:data:`_LAST_SCENE`;
        ``timings`` then gives 0 s for ``geometry`` and ``scene``).
    channel_albedo : dict of (str, int) -> (3,) float, or None
        In an RGB variant: every tile thread's albedo per colour channel, from the draft's
        colours (:func:`sim.colour.tile_channel_albedos`); the scene traces three channels.
    face : {"front", "back"}
        The face the light arrives at; for ``"back"``, ``draft`` is the file's draft turned over
        (:func:`weave.turnover.turned_over`) and the tile and scene are in the turned-over frame.
    """

    draft: Draft
    settings: WeaveSimSettings
    optics: dict
    tile: Tile
    scene: object
    variant: str
    timings: dict = field(default_factory=dict)
    defaults: dict = field(default_factory=dict)
    reused: bool = False
    channel_albedo: dict | None = None
    face: str = "front"

    def fingerprint(self) -> str:
        """A digest of what fixes the traced numbers: the tile (every yarn's mesh, period, z range,
        tolerance), the yarns' optics and settings and the Mitsuba variant (not the file's name).
        A resumed sweep must have the fingerprint it was begun with."""
        h = hashlib.blake2b(digest_size=16)
        tile = self.tile
        h.update(json.dumps({"optics": {s: yarn_record(dataclasses.asdict(o)) for s, o in sorted(self.optics.items())},
                             "settings": _settings_record(self.settings), "variant": self.variant,
                             "period": [float(v) for v in tile.period], "z_range": [float(v) for v in tile.z_range],
                             "tolerance_mm": float(tile.tolerance_mm)}, sort_keys=True, default=str).encode())
        if self.channel_albedo is not None:  # only then: monochrome fingerprints stay what they were
            h.update(json.dumps(_channel_record(self.channel_albedo), sort_keys=True).encode())
        h.update(memoryview(np.ascontiguousarray(tile.interlacement, dtype=np.uint8)))
        for yarn in tile.yarns:
            h.update(f"{yarn.system}:{yarn.thread}:{len(yarn.mesh.faces)}:{len(yarn.cap_faces)}".encode())
            h.update(memoryview(np.ascontiguousarray(yarn.mesh.vertices, dtype=np.float64)))
        return h.hexdigest()

    def described(self, result: SweepResult) -> SweepResult:
        """``result`` (a sweep of this fabric's scene) with the fabric's sidecar record in its ``meta``
        (:meth:`sidecar_record`; a colour record merged with the sweep's) and its timings added."""
        record = self.sidecar_record()
        if SIDECAR_COLOUR in record:  # the sweep's colour record (per-channel R, T, A) and the fabric's, merged
            record[SIDECAR_COLOUR] = {**result.meta.get(SIDECAR_COLOUR, {}), **record[SIDECAR_COLOUR]}
        return dataclasses.replace(result, meta={**result.meta, **record},
                                   timings={**result.timings, **self.timings})

    def sidecar_record(self) -> dict:
        """The sweep sidecar's ``fabric``, ``parameters`` and ``variant`` entries (:mod:`sim.sweepfile`)."""
        tile = self.tile
        return {
            SIDECAR_FABRIC: {"file": self.draft.source, "title": self.draft.title, "ends": self.draft.ends,
                             "picks": self.draft.picks, FABRIC_COVER: float(cover_factor(self.draft)["total"]),
                             FABRIC_OPTICAL_DEPTH: mean_optical_depth(self.draft, self.optics),
                             "defaults": self.defaults, **({} if self.face == "front" else {"face": self.face})},
            "parameters": {"optics": {s: yarn_record(dataclasses.asdict(o)) for s, o in self.optics.items()},
                           "settings": _settings_record(self.settings),
                           "tile": {"period_mm": [float(v) for v in tile.period],
                                    "z_range_mm": [float(v) for v in tile.z_range],
                                    "triangles": tile.triangle_count, "tolerance_mm": float(tile.tolerance_mm)}},
            "variant": self.variant,
            **({} if self.channel_albedo is None else {SIDECAR_COLOUR: {
                "channels": list(CHANNELS), "method": COLOUR_METHOD, "albedo": _channel_record(self.channel_albedo)}}),
        }


def _settings_record(config: WeaveSimSettings) -> dict:
    """The settings as a dict, without the fuzz, the coating and the surface where there are none and without an HG
    yarn's fibre fields (:func:`weave.yarn_schema.yarn_record`), so that fabrics without them keep the
    fingerprints and sidecars they had before any existed."""
    record = dataclasses.asdict(config)
    for system in SYSTEMS:
        record[system] = yarn_record(record[system])
    if fuzz_from_settings(config) is None:
        record.pop("fuzz")
    if coating_from_settings(config) is None:
        record.pop("coating")
    if surface_from_settings(config) is None:
        record.pop("surface")
    return record


def _channel_record(channel_albedo: dict) -> dict:
    """``{system: {thread: [r, g, b]}}`` (JSON-ready) of a tile's channel albedos."""
    out = {}
    for (system, thread), a in sorted(channel_albedo.items()):
        out.setdefault(system, {})[str(thread)] = [round(float(v), 9) for v in a]
    return out


def prepare_fabric(draft_or_path, *, optics: Mapping | None = None, variant: str | None = None,
                   tolerance_mm: float | None = None,
                   max_memory_gb: float | None = DEFAULT_MEMORY_BUDGET_GB, face: str = "front") -> PreparedFabric:
    """Read a draft (if given a path), apply optics overrides, build its yarn tile and tracer scene.

    Parameters
    ----------
    draft_or_path : weave.draft.Draft or str or Path
    optics : mapping, optional
        Overrides of the yarns' optics per yarn system: ``{"warp": {...}, "weft": {...}}``,
        each a :class:`sim.optics.YarnOptics` or a mapping with any of ``sigma_t_per_mm``
        (1/mm), ``albedo`` and ``g``. What is not given comes from the draft's
        ``[PRIVATE WEAVE-SIM]`` section (or the defaults of
        :class:`weave.private_settings.YarnSettings`).
    variant : str, optional
        Mitsuba variant (default ``$WEAVE_SIM_VARIANT`` or ``llvm_ad_mono``); it is set
        before the scene is built.
    tolerance_mm : float, optional
        Geometric tolerance of the yarn meshes, mm (default: that of
        :class:`weave.geometry.TileOptions`: 2 % of the thinnest yarn).
    max_memory_gb : float or None
        Memory budget of the tile and the scene, GB (default
        :data:`sim.budget.DEFAULT_MEMORY_BUDGET_GB`; None: none). Estimated before the meshes
        are built (:mod:`sim.budget`): a default tolerance is coarsened to fit it (with a
        warning), a given one or a repeat that cannot fit is refused, a draft clearly over it at once
        (:func:`sim.budget.check_draft`: its weave regions are named in the message).
    face : {"front", "back"}
        The face the light arrives at (default front); ``"back"`` builds the draft turned over
        (:func:`weave.turnover.turned_over`), in the turned-over frame of docs/formats.md.

    Returns
    -------
    PreparedFabric

    Raises
    ------
    InputError
        A missing or bad WIF file, a bad override or an unknown variant; a tile over the
        memory budget (one line: the triangles or crossings, the budget, what to pass).

    Warns
    -----
    weave.defaults.DefaultWarning
        Where a default stands in for what the draft does not say and drives the answer:
        yarns as thick as their spacing (touching), optics not given
        (:func:`weave.defaults.default_warnings`).
    """
    overrides = _optics_overrides(optics)
    check_face(face)
    if not isinstance(draft_or_path, Draft) and not Path(draft_or_path).is_file():
        raise InputError("no such WIF file", file=str(draft_or_path))

    from sim.variant import set_variant

    timings = {}
    t0 = time.perf_counter()
    variant = set_variant(variant).variant()  # checks the variant, starts Mitsuba
    timings["start"] = time.perf_counter() - t0

    t0 = time.perf_counter()
    draft = draft_or_path if isinstance(draft_or_path, Draft) else read_wif(draft_or_path)
    if face == "back":
        draft = turned_over(draft)
    config = settings(draft)
    for system, fields in overrides.items():
        config = override(config, system, **fields)
    overridden = {system: [f for f, v in fields.items() if v is not None] for system, fields in overrides.items()}
    defaults = describe_defaults(draft, config, overridden)
    for message in defaults["warnings"]:  # where a default, not the file, drives the answer
        warnings.warn(message, DefaultWarning, stacklevel=2)
    timings["read"] = time.perf_counter() - t0

    from sim.scene import build_scene
    from weave.geometry import build_tile, draft_tile_inputs

    check_draft(draft, max_memory_gb, tolerance_mm=tolerance_mm)  # at once, before anything is built
    repeat, tile_options = draft_tile_inputs(draft, tolerance_mm=tolerance_mm, **tile_limits(max_memory_gb))
    yarn_optics = optics_from_settings(config)
    fuzz, coating, surface = fuzz_from_settings(config), coating_from_settings(config), surface_from_settings(config)
    colour = variant.endswith("_rgb")  # the variant is the setting: RGB variants trace the draft's colours
    key = digest(repeat._asdict(), dataclasses.asdict(tile_options),
                 {s: dataclasses.asdict(o) for s, o in yarn_optics.items()}, variant,
                 *((draft.warp_colors, draft.weft_colors) if colour else ()),
                 *(() if fuzz is None else (dataclasses.asdict(fuzz),)),
                 *(() if coating is None else (dataclasses.asdict(coating),)),
                 *(() if surface is None else ({"surface": dataclasses.asdict(surface)},)))
    cached = _LAST_SCENE.get(key)  # drops a different fabric's scene before this one is built
    if cached is not None:
        tile, scene, channel_albedo = cached
        timings.update(geometry=0.0, scene=0.0)
    else:
        t0 = time.perf_counter()
        tile = build_tile(*repeat, tile_options)
        timings["geometry"] = time.perf_counter() - t0
        t0 = time.perf_counter()
        channel_albedo = tile_channel_albedos(draft, tile, yarn_optics) if colour else None
        scene = build_scene(tile, yarn_optics, channel_albedo=channel_albedo, fuzz=fuzz, coating=coating,
                            surface=surface)
        timings["scene"] = time.perf_counter() - t0
        _LAST_SCENE.put(key, (tile, scene, channel_albedo))
    return PreparedFabric(draft=draft, settings=config, optics=yarn_optics, tile=tile, scene=scene,
                          variant=variant, timings=timings, defaults=defaults, reused=cached is not None,
                          channel_albedo=channel_albedo, face=face)


def mean_optical_depth(draft: Draft, optics: Mapping) -> float:
    """Mean optical depth across one yarn: σ_t × mean thickness, averaged over warp and weft.

    Parameters
    ----------
    draft : Draft
    optics : mapping ``{"warp": YarnOptics, "weft": YarnOptics}``
    """
    thickness = {"warp": draft.warp_thickness_mm.mean(), "weft": draft.weft_thickness_mm.mean()}
    return float(sum(optics[s].sigma_t_per_mm * thickness[s] for s in thickness) / 2.0)


def _optics_overrides(optics: Mapping | None) -> dict:
    """``optics`` as ``{system: {field: value}}`` for :func:`weave.private_settings.override`."""
    if optics is None:
        return {}
    if not isinstance(optics, Mapping) or set(optics) - set(SYSTEMS):
        raise InputError(f"optics overrides are a mapping with the keys {' and '.join(SYSTEMS)}", section="optics")
    out = {}
    for system, value in optics.items():
        fields = dataclasses.asdict(value) if isinstance(value, YarnOptics) else dict(value)
        unknown = set(fields) - set(OPTICS_FIELDS)
        if unknown:
            raise InputError(f"unknown optics field(s) {', '.join(sorted(unknown))} for the {system}; "
                             f"use {', '.join(OPTICS_FIELDS)}", section="optics")
        out[system] = {k: v if v is None or quantity("yarn", k).choices else float(v) for k, v in fields.items()}
    return out


