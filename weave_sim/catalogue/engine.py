"""Build a catalogue: every fabric's stages as Dask tasks, then the static site.

:func:`build_catalogue` plans each fabric's stages (:data:`weave_sim.catalogue.stages.NEEDS`) and their
content addresses (:mod:`weave_sim.catalogue.store`), takes the finished ones from the store, and submits
the rest to a Dask distributed cluster — a :class:`distributed.LocalCluster` of ``workers``
processes by default, or the scheduler at ``scheduler`` (``tcp://host:8786``; its workers must
see the drafts and the site folder on a shared file system). One task per fabric and stage;
a task whose worker dies is run again elsewhere by the scheduler, and since a stage publishes
its folder by one rename (and every stage is deterministic) nothing is lost, duplicated or
changed. A stage that fails (bad input, a sweep over its time budget, a crash) fails its
fabric's later stages without running them; the other fabrics go on. Then
:func:`weave_sim.catalogue.site.write_site` writes the pages.
"""

from __future__ import annotations

import dataclasses
import functools
import logging
import os
import re
import shutil
import time
import warnings
from dataclasses import dataclass, field
from pathlib import Path

from weave_sim.catalogue.stages import NEEDS, STAGES, Settings, run_stage
from weave_sim.catalogue.store import STORE, Store, file_sha256, stage_address
from weave.atomic import write_text
from weave.errors import InputError
from weave.wif import read_wif


@dataclass
class FabricEntry:
    """One fabric of the catalogue: its draft, its folder name in the site and its stages' results."""

    path: Path
    slug: str
    sha256: str = ""
    addresses: dict = field(default_factory=dict)
    results: dict = field(default_factory=dict)
    #: The catalogue's settings with this draft's variant (:meth:`Settings.for_fabric`) and why.
    settings: Settings | None = None
    variant_note: str | None = None

    @property
    def failure(self) -> dict | None:
        """The first failed stage's result (``stage``, ``error``, ``input_error``), or None."""
        for stage in STAGES:
            result = self.results.get(stage)
            if result is not None and not result["ok"]:
                return result
        return None


@dataclass
class CatalogueResult:
    """What :func:`build_catalogue` did.

    fabrics : the entries, in the order given
    computed, cached : (slug, stage) pairs run in this build and taken from the store
    seconds : wall time of the whole build
    """

    site: Path
    fabrics: list
    computed: list
    cached: list
    seconds: float
    #: With ``settings.region == "all"``: each draft of several regions's curtain textured by region
    #: (:func:`region_curtains`).
    region_curtains: list = field(default_factory=list)

    @property
    def failed(self) -> list:
        return [f for f in self.fabrics if f.failure is not None]

    def exit_status(self) -> int:
        """0 when every fabric is complete; 2 when failures are all bad input (as the CLI's); else 1."""
        failures = [f.failure for f in self.failed]
        if not failures:
            return 0
        return 2 if all(f.get("input_error") for f in failures) else 1


def check_workers(workers: int | None) -> None:
    """InputError unless ``workers`` (the LocalCluster's processes) is None or at least 1."""
    if workers is not None and workers < 1:
        raise InputError(f"--workers must be at least 1, not {workers}", section="--workers")


def slugs(paths) -> list:
    """Folder names of the fabrics in the site: the file stem, lower case, made unique."""
    seen, out = {}, []
    for path in paths:
        base = re.sub(r"[^a-z0-9]+", "-", Path(path).stem.lower()).strip("-") or "fabric"
        n = seen.get(base, 0) + 1
        seen[base] = n
        out.append(base if n == 1 else f"{base}-{n}")
    return out


def execute_stage(stage: str, fabric: str, store_root: str, address: str, settings: Settings, *needed) -> dict:
    """One task: run ``stage`` of ``fabric`` unless the store has it; its result as a dict.

    ``needed`` are the results of the stages ``stage`` needs (in :data:`NEEDS` order). A failed
    one is passed on unchanged (its fabric's stage fails without running). Never raises for a
    stage's own failure: the result says ``ok: False`` with the error's first line.
    """
    for result in needed:
        if not result["ok"]:
            return result
    store = Store(store_root)
    summary = store.summary(address)
    if summary is not None:
        return {"ok": True, "stage": stage, "address": address, "summary": summary, "computed": False}
    inputs = {name: str(store.folder(r["address"])) for name, r in zip(NEEDS[stage], needed)}
    scratch = store.scratch(address)
    t0 = time.perf_counter()
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            summary = run_stage(stage, Path(fabric), scratch, inputs, settings)
        # the store's folders named by the files alone: the same notes in every site and on every worker
        local = [str(scratch) + os.sep, *(folder + os.sep for folder in inputs.values())]
        summary["warnings"] = sorted({functools.reduce(lambda m, f: m.replace(f, ""), local,
                                                       str(w.message).splitlines()[0]) for w in caught})
        store.publish(scratch, address, summary)
    except Exception as exc:  # the fabric fails, the catalogue goes on
        shutil.rmtree(scratch, ignore_errors=True)
        line = str(exc).splitlines()[0] if str(exc) else ""
        bad_input = isinstance(exc, InputError)  # its message is the user's; anything else is a bug: say what
        message = line if bad_input else f"internal error: {type(exc).__name__}: {line}"
        return {"ok": False, "stage": stage, "error": message, "input_error": bad_input}
    return {"ok": True, "stage": stage, "address": address, "summary": summary, "computed": True,
            "seconds": time.perf_counter() - t0}


def plan(paths, settings: Settings) -> list:
    """The fabric entries with every stage's content address (a missing or malformed draft fails its
    entry at once)."""
    entries = []
    for path, slug in zip(paths, slugs(paths)):
        entry = FabricEntry(Path(path), slug)
        try:
            entry.sha256 = file_sha256(path)
            draft = read_wif(path)  # a malformed draft fails here, in milliseconds, not on a worker
        except (OSError, InputError) as exc:
            error = (str(exc).splitlines()[0] if isinstance(exc, InputError)
                     else f"{path}: cannot read the draft ({exc.strerror or exc})")
            entry.results["draft"] = {"ok": False, "stage": "draft", "input_error": True, "error": error}
        if entry.failure is not None:
            entries.append(entry)
            continue
        entry.settings, entry.variant_note = settings.for_fabric(draft)
        for stage in STAGES:
            needs = {n: entry.addresses[n] for n in NEEDS[stage]}
            entry.addresses[stage] = stage_address(stage, entry.sha256, entry.settings.relevant(stage), needs)
        entries.append(entry)
    return entries


def region_fabrics(paths, region: str, folder: Path) -> list:
    """The drafts of ``paths`` region by region (``settings.region``): each readable draft replaced by the WIF
    of each region :func:`weave.regions.select_regions` picks, its repeat alone
    (:func:`weave.regions.region_draft`), written to ``folder/<16 hex of the draft's SHA-256>/<stem>.<NAME>.wif``
    (the same bytes every time, so the regions' stages are found in the store again); a draft that cannot be
    read is kept, to fail its entry in :func:`plan`.

    Raises
    ------
    InputError
        A draft without the region named (one line listing its regions), before anything is written.
    """
    from weave.regions import region_draft, select_regions
    from weave.wif_writer import write_wif

    chosen = []
    for path in map(Path, paths):
        try:
            draft, digest = read_wif(path), file_sha256(path)
        except (OSError, InputError):
            chosen.append((path, None))
            continue
        for one in select_regions(draft, region):
            chosen.append((_region_wif(folder, path, digest, one), write_wif(region_draft(draft, one))))
    for target, text in chosen:
        if text is not None:
            target.parent.mkdir(parents=True, exist_ok=True)
            write_text(target, text)
    return [target for target, _ in chosen]


def _region_wif(folder: Path, path: Path, digest: str, region) -> Path:
    """Where :func:`region_fabrics` writes ``region`` of the draft ``path`` (SHA-256 ``digest``)."""
    return folder / digest[:16] / f"{path.stem}.{region.name}.wif"


@dataclass
class RegionCurtain:
    """A draft of several weave regions in a ``region="all"`` catalogue: its regions' WIFs (the entries' drafts)
    and the result of its curtain textured by region (:func:`region_curtains`; ``ok``, ``address``, ``files``
    or ``error``)."""

    path: Path
    sha256: str
    regions: list
    wifs: list
    result: dict = field(default_factory=dict)


def region_groups(paths, folder: Path) -> list:
    """The :class:`RegionCurtain` of each readable draft of ``paths`` with more than one weave region (their WIFs
    where :func:`region_fabrics` writes them under ``folder``)."""
    from weave.regions import weave_regions

    groups = []
    for path in map(Path, paths):
        try:
            draft, digest = read_wif(path), file_sha256(path)
        except (OSError, InputError):
            continue
        regions = weave_regions(draft.interlacement())
        if len(regions) > 1:
            groups.append(RegionCurtain(path, digest, regions, [_region_wif(folder, path, digest, r) for r in regions]))
    return groups


def region_curtains(groups: list, entries: list, store: Store, settings: Settings) -> list:
    """Render each group's curtain textured by region (:func:`weave_sim.render.stage.regions_render_stage`, a still
    at the catalogue's size, day and evening) from its region entries' fits, into the store (addressed by those
    fits and the render's settings: a second build takes it from there), in this process; a group whose region
    failed, or whose render fails, says so in its ``result``. Returns ``groups``."""
    from weave_sim.render.regions import region_fits
    from weave_sim.render.render_scene import DEFAULT_VARIANT
    from weave_sim.render.stage import regions_render_stage

    by_path = {Path(e.path): e for e in entries}
    for group in groups:
        members = [by_path.get(Path(w)) for w in group.wifs]
        fits = [m.results.get("fit") if m is not None else None for m in members]
        if not all(f and f["ok"] for f in fits):
            group.result = {"ok": False, "error": "a region's fit did not finish"}
            continue
        relevant = {k: v for k, v in settings.relevant("render").items() if k not in ("frames", "fps")}
        address = stage_address("regions", group.sha256, relevant,
                                {r.name: f["address"] for r, f in zip(group.regions, fits)})
        summary = store.summary(address)
        if summary is None:
            scratch = store.scratch(address)
            try:
                options = dataclasses.replace(settings.render_options(), frames=1)
                region_set = region_fits(read_wif(group.path), group.regions,
                                         [store.folder(f["address"]) for f in fits], group.wifs,
                                         variant=options.variant or DEFAULT_VARIANT, file=group.path)
                summary = regions_render_stage(region_set, scratch, options).summary
                store.publish(scratch, address, summary)
            except Exception as exc:  # the catalogue goes on; the pages say what failed
                shutil.rmtree(scratch, ignore_errors=True)
                group.result = {"ok": False, "error": str(exc).splitlines()[0] if str(exc) else type(exc).__name__}
                continue
        group.result = {"ok": True, "address": address, "files": summary["files"]}
    return groups


def build_catalogue(fabrics, site, *, settings: Settings | None = None, scheduler: str | None = None,
                    workers: int | None = None, progress: bool = True) -> CatalogueResult:
    """Build (or bring up to date) the catalogue of ``fabrics`` in the folder ``site``.

    Parameters
    ----------
    fabrics : list of str or Path
        The WIF drafts, in the order the index lists them first.
    site : str or Path
        The site folder: ``index.html``, ``fabrics/<slug>/`` and the store ``.store/``.
    settings : Settings, optional
        Sweep error, seed, render size and animation (default :class:`Settings`).
    scheduler : str, optional
        Address of a running Dask scheduler; default a LocalCluster of ``workers`` processes.
    workers : int, optional
        Worker processes of the LocalCluster (default :data:`fit.selection.MACHINE_WORKERS`).
    progress : bool
        A progress bar over fabrics and stages on stderr.

    Returns
    -------
    CatalogueResult
        ``exit_status()`` is what ``weave-sim catalogue`` returns.
    """
    from weave_sim.catalogue.site import write_site

    clock = time.perf_counter()
    settings = (settings or Settings()).resolved()
    settings.check()
    check_workers(workers)
    site = Path(site)
    store = Store(site / STORE)
    groups = []
    if settings.region is not None:  # every draft's regions chosen before anything is written
        if settings.region == "all":
            groups = region_groups(fabrics, store.root / "regions")
        fabrics = region_fabrics(fabrics, settings.region, store.root / "regions")
    store.root.mkdir(parents=True, exist_ok=True)
    store.clear_scratch()
    entries = plan([Path(p) for p in fabrics], settings)
    todo = []
    for entry in entries:
        if entry.failure is not None:  # its draft could not be read
            continue
        for stage in STAGES:
            summary = store.summary(entry.addresses[stage])
            if summary is None:
                todo.append((entry, stage))
            else:
                entry.results[stage] = {"ok": True, "stage": stage, "address": entry.addresses[stage],
                                        "summary": summary, "computed": False}
    bar = _bar(progress, len(entries) * len(STAGES))
    if bar is not None:
        bar.update(sum(len(e.results) for e in entries))
    if todo:  # a catalogue that is up to date starts no cluster
        _run_tasks(todo, store, settings, scheduler, workers, bar)
    if bar is not None:
        bar.close()
    store.clear_scratch()  # what a lost worker left half-written
    computed, cached = [], []
    for entry in entries:
        for stage, result in entry.results.items():
            if result["ok"]:
                (computed if result.get("computed") else cached).append((entry.slug, stage))
    region_curtains(groups, entries, store, settings)
    result = CatalogueResult(site=site, fabrics=entries, computed=computed, cached=cached,
                             seconds=time.perf_counter() - clock, region_curtains=groups)
    write_site(result, store, settings)
    return result


def _run_tasks(todo, store: Store, settings: Settings, scheduler, workers, bar) -> None:
    """Submit the ``todo`` (entry, stage) pairs, each after the stages it needs; gather their results."""
    from distributed import as_completed

    with _client(scheduler, workers) as client:
        futures, by_address, owners = {}, {}, {}
        for entry, stage in todo:  # in stage order within a fabric: a needed stage is submitted first
            address = entry.addresses[stage]
            future = by_address.get(address)  # the same draft twice: its stages run once
            if future is None:
                needed = [futures.get((entry.slug, n)) or entry.results[n] for n in NEEDS[stage]]
                future = client.submit(execute_stage, stage, str(entry.path.resolve()), str(store.root.resolve()),
                                       address, entry.settings, *needed, key=f"{stage}-{entry.slug}-{address[:12]}",
                                       pure=False)
                by_address[address] = future
            futures[(entry.slug, stage)] = future
            owners.setdefault(future.key, []).append((entry, stage))
        for future in as_completed(list(by_address.values())):
            for entry, stage in owners[future.key]:
                entry.results[stage] = future.result()
                if bar is not None:
                    bar.set_postfix_str(f"{entry.slug}: {stage}", refresh=False)
                    bar.update(1)


class _client:
    """A Dask client on ``scheduler``, or on a LocalCluster of ``workers`` processes it owns."""

    def __init__(self, scheduler: str | None, workers: int | None):
        self.scheduler, self.workers = scheduler, workers
        self.cluster = self.client = None

    def __enter__(self):
        import dask
        from distributed import Client, LocalCluster

        if self.scheduler:
            self.client = Client(self.scheduler, timeout="30s")
        else:
            from fit.selection import MACHINE_WORKERS

            n = self.workers or MACHINE_WORKERS
            # Dask starts its workers with MALLOC_TRIM_THRESHOLD_=65536: glibc then hands freed memory
            # back to the system at once, and the stages' many large numpy temporaries are paged in
            # again and again (the auto fit of plain.wif 12.7 s in such a worker, 8.6 s without it).
            environ = {k: v for k, v in dask.config.get("distributed.nanny.pre-spawn-environ").items()
                       if k != "MALLOC_TRIM_THRESHOLD_"}
            with dask.config.set({"distributed.nanny.pre-spawn-environ": environ}):
                self.cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                                            dashboard_address=None, silence_logs=logging.CRITICAL)
            self.client = Client(self.cluster)
        return self.client

    def __exit__(self, *exc):
        self.client.close()
        if self.cluster is not None:
            self.cluster.close()


def _bar(enabled: bool, total: int):
    if not enabled:
        return None
    from tqdm import tqdm

    return tqdm(total=total, unit="stage", desc="catalogue", dynamic_ncols=True)
