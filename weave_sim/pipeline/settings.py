"""How the pipeline runs: :class:`PipelineSettings`, one frozen object for every stage."""

from __future__ import annotations

from dataclasses import dataclass

from weave.errors import InputError

#: The sides a run simulates and fits, by ``side`` (its fits in this order).
FIT_SIDES = {"T": ("T",), "R": ("R",), "both": ("T", "R")}
#: The models that can fit a reflection: any other is replaced by ``auto`` for the R fit.
REFLECTION_MODELS = ("auto", "reflect-lobe")


@dataclass(frozen=True)
class PipelineSettings:
    """What the pipeline's stages are run with (:func:`weave_sim.pipeline.run_pipeline`).

    The defaults are those of ``weave-sim run``. Checked when made (InputError, one line whose
    section names the command-line option).

    Attributes
    ----------
    rel_error : float in (0, 1)
        Median relative standard error the sweep stops at (default 0.03).
    seed : int >= 0
        Seed of the sweep.
    preset : str
        The sweep layout (``"ogm3"``, docs/formats.md; or a preset JSON file).
    side : {"T", "R", "both"}
        Simulate and fit transmission (default), reflection or both; the Klems file needs the
        transmission fit (``both``: all of its blocks).
    model : str
        The macroscopic model fitted (``"auto"``: chosen by cross-validation, :func:`fit.select_model`);
        the reflection fit takes ``auto`` where ``model`` cannot fit a reflection.
    variant : str or None
        Mitsuba variant of the tracer and of the Klems file's ballistic part (None: decided by the
        draft, :meth:`for_draft`: ``$WEAVE_SIM_VARIANT``, else ``llvm_ad_rgb`` for a draft of more
        than one thread colour, else ``llvm_ad_mono``); an RGB variant traces the draft's colours.
    progress : bool
        A progress bar of the sweep on stderr (on a terminal).
    workers : int >= 1 or None
        Processes fitting the ``auto`` candidates side by side (None: :data:`fit.selection.MACHINE_WORKERS`;
        the result does not depend on it).
    drawdown_dpi : int > 0
        Resolution of ``drawdown.png``, dots per inch.
    tile_mesh : bool
        Write the tile's mesh (``tile.ply``) beside its picture.
    sweep_title, fit_title : str
        Titles of ``sweep.png`` and ``fit.png``, :meth:`str.format` templates of ``fabric`` (the
        draft's file name), ``sweep`` (the sweep's), ``preset``, ``variant``, ``model`` and
        ``log10_rms``.
    portable : bool
        Files name each other by their names alone, as in a folder published on its own (the
        catalogue's): the fit's PARAMS.json names ``sweep.csv``, linked beside it with its
        sidecar, and the Klems file its fits by their file names. Else by the paths they were
        read from.
    mitsuba : bool
        The Klems stage also writes ``bsdf.xml``, the Mitsuba 3 fragment of the fits
        (:func:`fit.export.mitsuba_snippet`, paths relative to the fits' folder).
    max_memory_gb : float > 0 or None
        Memory budget of the tile and the tracer scene, GB (default
        :data:`sim.budget.DEFAULT_MEMORY_BUDGET_GB`; None: none): a draft that cannot fit is refused before
        any file is written (:func:`sim.budget.check_draft`), a default mesh tolerance coarsened to fit.
    region : str or None
        Run on one weave region of the draft, by name (``"A"``, ...; :func:`weave.regions.weave_regions`),
        on its own repeat, or on each region (``"all"``); None: the draft as it stands.

    Examples
    --------
    >>> PipelineSettings(rel_error=0.05, side="both").fit_sides
    ('T', 'R')
    >>> PipelineSettings(model="two-lobe").model_for("R")
    'auto'
    >>> PipelineSettings(rel_error=3)
    Traceback (most recent call last):
    ...
    weave.errors.InputError: [--rel-error]: --rel-error must lie in (0, 1), not 3
    """

    rel_error: float = 0.03
    seed: int = 0
    preset: str = "ogm3"
    side: str = "T"
    model: str = "auto"
    variant: str | None = None
    progress: bool = False
    workers: int | None = None
    drawdown_dpi: int = 150
    tile_mesh: bool = True
    sweep_title: str = "{fabric}: {preset}, {variant}"
    fit_title: str = "{sweep}: {model}, log10 RMS {log10_rms:.3f}"
    portable: bool = False
    mitsuba: bool = False
    max_memory_gb: float | None = 4.0
    region: str | None = None

    def __post_init__(self):
        from fit.models import MODEL_NAMES

        if not 0 < self.rel_error < 1:
            raise InputError(f"--rel-error must lie in (0, 1), not {self.rel_error}", section="--rel-error")
        if not (isinstance(self.seed, int) and self.seed >= 0):
            raise InputError(f"--seed must be a non-negative integer, not {self.seed!r}", section="--seed")
        if self.side not in FIT_SIDES:
            raise InputError(f"--side must be one of {', '.join(FIT_SIDES)}, not {self.side!r}", section="--side")
        if self.model != "auto" and self.model not in MODEL_NAMES:
            raise InputError(f"unknown model {self.model!r}; choose auto or one of {', '.join(MODEL_NAMES)}",
                             section="--model")
        if self.workers is not None and not (isinstance(self.workers, int) and self.workers >= 1):
            raise InputError(f"--workers must be at least 1, not {self.workers!r}", section="--workers")
        if self.max_memory_gb is not None and not self.max_memory_gb > 0:
            raise InputError(f"--max-memory-gb must be positive, not {self.max_memory_gb!r}", section="--max-memory-gb")
        if not (isinstance(self.drawdown_dpi, int) and self.drawdown_dpi > 0):
            raise InputError(f"--dpi {self.drawdown_dpi}: must be positive", section="--dpi")

    @property
    def fit_sides(self) -> tuple:
        """The sides fitted, transmission first."""
        return FIT_SIDES[self.side]

    @property
    def fit_workers(self) -> int:
        """:attr:`workers`, or :data:`fit.selection.MACHINE_WORKERS` where it is None."""
        from fit.selection import MACHINE_WORKERS

        return MACHINE_WORKERS if self.workers is None else self.workers

    def for_draft(self, draft) -> tuple:
        """``(settings, note)``: these settings with the variant the draft runs in
        (:func:`sim.variant.variant_for_draft`: :attr:`variant` when given) and the line that says
        why, where the draft's colours chose it (else None)."""
        import dataclasses

        from sim.variant import variant_for_draft

        choice = variant_for_draft(draft, self.variant)
        return dataclasses.replace(self, variant=choice.variant), choice.note

    def model_for(self, side: str) -> str:
        """The model fitted to ``side`` (:attr:`model`, or ``auto`` for a reflection it cannot fit)."""
        return self.model if side == "T" or self.model in REFLECTION_MODELS else "auto"
