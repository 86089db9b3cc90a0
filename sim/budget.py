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

from dataclasses import dataclass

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
