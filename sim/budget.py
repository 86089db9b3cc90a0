"""The memory a simulation will take, estimated before the tile and the scene are built.

A sweep's memory is the tile's meshes and the tracer scene (the mesh in float32, its
acceleration structure, the per-face medium and normal tables), all proportional to the
triangles of ONE tile (:func:`sim.scene.build_scene` holds the tile alone by default, or
instances of it; only ``instanced=False`` copies would hold nine), on top of a fixed base (Python, Mitsuba, Dr.Jit's LLVM backend); the photon tallies of a batch are
small beside them. The constants below are peaks measured on real drafts (about 1 M to
19 M triangles per tile); ``bench/bench_real_drafts.py`` sets the estimate beside the measured
peak of every draft:

* building the tile (sections, meshes, the overlap check): about 150 bytes per triangle;
* the tile kept while the scene is built, plus the scene's own peak while Embree builds its
  BVH: about 90 + 255 bytes per triangle (steady afterwards: about 90 + 160).

A budget (default :data:`DEFAULT_MEMORY_BUDGET_GB`) becomes a bound on the tile's
triangles (and, for the geometry's own per-crossing arrays, on the crossings of the repeat):
:func:`weave.geometry.build_tile_report` predicts the triangle count before meshing and
coarsens a default tolerance to fit it, or refuses with one line saying what to pass.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

from weave.last_build import LastBuild

#: Default memory budget of a simulation, GB (2**30 bytes).
DEFAULT_MEMORY_BUDGET_GB = 4.0
#: Process memory besides the tile and scene: Python, numpy, Mitsuba, Dr.Jit's LLVM backend, the
#: photon tallies of a batch and the fit, bytes: an upper estimate.
BASE_BYTES = 450 * 2**20
#: Peak bytes per triangle of one tile while the tile is built.
GEOMETRY_BYTES_PER_TRIANGLE = 150
#: Bytes per triangle of the tile kept in memory (vertices, faces, trimesh caches).
TILE_BYTES_PER_TRIANGLE = 90
#: Peak bytes per triangle of one tile while the scene is built (float32 mesh, Embree BVH,
#: per-face tables, numpy temporaries), on top of the tile.
SCENE_BYTES_PER_TRIANGLE = 255
#: Bytes per crossing (ends × picks of the repeat) of the geometry's own arrays before any
#: mesh (crossing samples, the fine grid along every yarn), an upper estimate.
GEOMETRY_BYTES_PER_CROSSING = 8 * 1024
#: How far over the limit a draft's region-by-region estimate of its triangles must be for
#: :func:`check_draft` to refuse it on that alone (the sampler's: 24.1 M against the repeat's own 21.8 M).
ESTIMATE_MARGIN = 1.25
#: The last draft :func:`check_draft` passed, inside :func:`weave.last_build.reusing` (``weave-sim run``).
_LAST_CHECK = LastBuild()


@dataclass(frozen=True)
class MemoryPlan:
    """A memory budget in the units the geometry speaks.

    Attributes
    ----------
    budget_bytes : int
    max_triangles : int
        Most triangles one tile may have.
    max_crossings : int
        Most crossings the repeat may have.
    """

    budget_bytes: int
    max_triangles: int
    max_crossings: int

    @property
    def note(self) -> str:
        """What a refusal appends: the budget and the option that raises it."""
        return f" (memory budget {self.budget_bytes / 2**30:g} GB; --max-memory-gb raises it)"


def tile_limits(budget_gb: float | None) -> dict:
    """The :class:`weave.geometry.TileOptions` fields of a memory budget of ``budget_gb`` GB (``max_triangles``,
    ``max_crossings``, ``limit_note``); none for None."""
    if budget_gb is None:
        return {}
    memory = plan(budget_gb)
    return dict(max_triangles=memory.max_triangles, max_crossings=memory.max_crossings, limit_note=memory.note)


def peak_bytes(triangles: int) -> int:
    """Estimated peak memory of a sweep whose tile has ``triangles`` triangles, bytes."""
    per = max(GEOMETRY_BYTES_PER_TRIANGLE, TILE_BYTES_PER_TRIANGLE + SCENE_BYTES_PER_TRIANGLE)
    return int(BASE_BYTES + per * int(triangles))


def plan(budget_gb: float = DEFAULT_MEMORY_BUDGET_GB) -> MemoryPlan:
    """The tile limits of a memory budget of ``budget_gb`` GB.

    Raises
    ------
    InputError
        A budget that is not positive, or below the fixed base.
    """
    from weave.errors import InputError

    if not budget_gb > 0:
        raise InputError(f"the memory budget must be positive, not {budget_gb!r} GB", section="--max-memory-gb")
    budget = int(budget_gb * 2**30)
    room = budget - BASE_BYTES
    if room <= 0:
        raise InputError(f"a memory budget of {budget_gb:g} GB is below what Mitsuba itself takes "
                         f"({BASE_BYTES / 2**30:.2f} GB)", section="--max-memory-gb")
    per = max(GEOMETRY_BYTES_PER_TRIANGLE, TILE_BYTES_PER_TRIANGLE + SCENE_BYTES_PER_TRIANGLE)
    return MemoryPlan(budget_bytes=budget, max_triangles=room // per,
                      max_crossings=room // GEOMETRY_BYTES_PER_CROSSING)


def check_draft(draft, budget_gb: float | None = DEFAULT_MEMORY_BUDGET_GB, **overrides) -> int:
    """Refuse a draft whose tile cannot fit the memory budget before anything is built or written.

    The tile's triangles at the coarsest tolerance the budget may choose are estimated region by region
    (:func:`weave.regions.weave_regions`): each region's own small repeat is predicted
    (:func:`weave.geometry.predict_tile_triangles`, no mesh) and scaled by the crossings it covers in the
    draft's repeat, so that a sampler of hundreds of threads is judged in a fraction of a second; a draft of one
    region is predicted as it stands, and so is a draft estimated within :data:`ESTIMATE_MARGIN` of the limit.
    ``overrides`` are those of :func:`weave.geometry.draft_tile_inputs` (``tolerance_mm``, ``crimp``, ...). The
    exact check of :func:`weave.geometry.build_tile_report` still follows when the tile is built.

    Returns
    -------
    int
        The estimated triangles (0 with no budget).

    Raises
    ------
    InputError
        A bad budget; a repeat over the budget's crossings, or a tile estimated over its triangles: one line
        with the repeat, the estimate, and the ways out (``--max-memory-gb``; ``--region`` and the regions
        found where the draft has several).
    """
    from weave.errors import InputError
    from weave.geometry import draft_tile_inputs, predict_tile_triangles
    from weave.last_build import digest
    from weave.regions import choices_line, region_draft, weave_regions

    if budget_gb is None:
        return 0
    memory = plan(budget_gb)
    repeat, options = draft_tile_inputs(draft, **overrides)
    key = digest(repeat._asdict(), dataclasses.asdict(options), float(budget_gb))
    passed = _LAST_CHECK.get(key)  # run's stages check the same draft up to four times
    if passed is not None:
        return passed
    picks, ends = repeat.interlacement.shape
    regions = weave_regions(repeat.interlacement)
    ways = f"; {choices_line(regions)}" if len(regions) > 1 else ""
    where = f"the repeat of {ends} × {picks} threads"
    if ends * picks > memory.max_crossings:
        raise InputError(f"{where} has {ends * picks:,} crossings, more than the {memory.max_crossings:,} that fit "
                         f"the memory budget{memory.note}{ways}", file=draft.source, section="memory")
    if len(regions) == 1:
        triangles = predict_tile_triangles(*repeat, options)
    else:
        triangles = 0
        for region in regions:
            one, one_options = draft_tile_inputs(region_draft(draft, region), **overrides)
            per_crossing = predict_tile_triangles(*one, one_options) / one.interlacement.size
            triangles += per_crossing * round(region.fraction * ends * picks)
        triangles = int(triangles)
        if triangles > memory.max_triangles and triangles <= ESTIMATE_MARGIN * memory.max_triangles:
            triangles = predict_tile_triangles(*repeat, options)  # too close to call: the repeat itself
    if triangles > memory.max_triangles:
        raise InputError(f"{where} needs about {triangles / 1e6:.3g} M triangles (about "
                         f"{peak_bytes(triangles) / 2**30:.3g} GB), more than the {memory.max_triangles / 1e6:.3g} M "
                         f"that fit the memory budget{memory.note}{ways}", file=draft.source, section="memory")
    _LAST_CHECK.put(key, triangles)
    return triangles
