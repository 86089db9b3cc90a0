"""The curtain catalogue: many fabrics through the whole pipeline, on Dask, into a static site.

One call builds or brings up to date a catalogue::

    from weave_sim.catalogue import Settings, build_catalogue
    result = build_catalogue(["plain.wif", "twill.wif"], "site/", settings=Settings(frames=12))
    result.exit_status()    # 0: every fabric complete

:mod:`weave_sim.catalogue.stages` (what each stage of a fabric writes), :mod:`weave_sim.catalogue.store` (the
content-addressed results that make reruns free), :mod:`weave_sim.catalogue.engine` (the Dask tasks),
:mod:`weave_sim.catalogue.site` (the pages). It drives weave, sim, fit, twin and render and sits above
them all; only the command line imports it.
"""

from weave_sim.catalogue.engine import CatalogueResult, build_catalogue
from weave_sim.catalogue.stages import STAGES, Settings

__all__ = ["CatalogueResult", "STAGES", "Settings", "build_catalogue"]
