"""What a Klems file needs from the fabric behind a fit, as data: the ballistic part, the thickness, the name.

A fit to a simulated sweep describes the *scattered* light only: the unscattered
(ballistic) transmittance T_b is the sweep's known offset (docs/formats.md, "The quantity").
A Klems file needs T_b averaged over each of its 145 incident patches instead. Finding
these facts may take the fabric's tile (:func:`weave_sim.twin.klems_fabric.fabric_for_export`
rebuilds it with ``sim``); :func:`fit.export.export_klems` only writes what it is given.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass
class ExportFabric:
    """The fabric facts a Klems export writes beside the model.

    Attributes
    ----------
    name : str
        The draft's title (or the source's stem / material name).
    thickness_mm : float or None
        The tile's thickness (z extent), or the source Klems file's; None when unknown.
    ballistic : (n,) float or None
        T_b per front-incident Klems patch; None when the fit's data held the direct part
        themselves (a Klems or measured source) or carry no ballistic record.
    openness : float or None
        T_b in the normal-incidence patch (or the source file's openness).
    note : str
        Where these came from (for the file's header comment).
    warnings : list of str
    """

    name: str = ""
    thickness_mm: float | None = None
    ballistic: np.ndarray | None = None
    openness: float | None = None
    note: str = ""
    warnings: list = None

    def __post_init__(self):
        self.warnings = list(self.warnings or [])
