"""Instrument presets: which light and camera directions a sweep visits (data, not code).

A preset is a JSON file with four axes, each either an explicit list of angles in
degrees or an inclusive range ``{"start": a, "stop": b, "step": h}``::

    {"name": "ogm3",
     "light_elevation_deg":  {"start": 40, "stop": 70, "step": 10},
     "light_azimuth_deg":    {"start": 0,  "stop": 330, "step": 30},
     "camera_elevation_deg": {"start": 10, "stop": 88, "step": 2},
     "camera_azimuth_deg":   [0]}

Built-in presets live in ``sim/presets/<name>.json``; another instrument (or another
reading of the paper) is a new file, passed by name or by path.

Row order (docs/formats.md): light elevation, light azimuth, camera elevation, camera azimuth,
outer to inner. A sweep row ``k`` is light configuration ``k // C`` and camera
configuration ``k % C`` with ``C`` camera configurations.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import numpy as np

from weave.errors import InputError
from weave.frame import direction

AXES = ("light_elevation_deg", "light_azimuth_deg", "camera_elevation_deg", "camera_azimuth_deg")


@dataclass(frozen=True)
class Preset:
    """The directions of one sweep layout.

    Attributes
    ----------
    name : str
    description : str
    light_elevation_deg, light_azimuth_deg, camera_elevation_deg, camera_azimuth_deg : (n,) float
        The axes, degrees (docs/formats.md angles: elevation from the sample plane, azimuth from +x).
    source : str
        The file it was read from.
    """

    name: str
    description: str
    light_elevation_deg: np.ndarray
    light_azimuth_deg: np.ndarray
    camera_elevation_deg: np.ndarray
    camera_azimuth_deg: np.ndarray
    source: str = ""

    @property
    def light_angles(self) -> np.ndarray:
        """(L, 2) float, degrees: (elevation, azimuth) of each light configuration in row order."""
        return _outer(self.light_elevation_deg, self.light_azimuth_deg)

    @property
    def camera_angles(self) -> np.ndarray:
        """(C, 2) float, degrees: (elevation, azimuth) of each camera configuration in row order."""
        return _outer(self.camera_elevation_deg, self.camera_azimuth_deg)

    @property
    def light_dirs(self) -> np.ndarray:
        """(L, 3) unit vectors from the sample towards the light (front, z > 0)."""
        a = self.light_angles
        return direction(a[:, 0], a[:, 1], back=False)

    def camera_dirs(self, side: str) -> np.ndarray:
        """(C, 3) unit vectors from the sample towards the camera.

        Parameters
        ----------
        side : {"T", "R"}
            ``"T"``: transmission, cameras on the back (z < 0); ``"R"``: reflection, the
            same elevations and azimuths on the front (z > 0).
        """
        if side not in ("T", "R"):
            raise ValueError(f"side must be 'T' or 'R', not {side!r}")
        a = self.camera_angles
        return direction(a[:, 0], a[:, 1], back=(side == "T"))

    def rows(self, side: str) -> dict:
        """The per-row angles and directions of one side, in docs/formats.md row order.

        Row ``k`` is light configuration ``k // C`` and camera configuration ``k % C``.

        Parameters
        ----------
        side : {"T", "R"}
            As in :meth:`camera_dirs`.

        Returns
        -------
        dict of str -> array
            ``light_elevation_deg``, ``light_azimuth_deg``, ``camera_elevation_deg``,
            ``camera_azimuth_deg`` : (L*C,) float, degrees; ``incident`` (L*C, 3) unit vectors
            towards the light, ``outgoing`` (L*C, 3) towards the camera.
        """
        n_l, n_c = self.n_lights, self.n_cameras
        lights, cameras = self.light_angles, self.camera_angles
        return {"light_elevation_deg": np.repeat(lights[:, 0], n_c),
                "light_azimuth_deg": np.repeat(lights[:, 1], n_c),
                "camera_elevation_deg": np.tile(cameras[:, 0], n_l),
                "camera_azimuth_deg": np.tile(cameras[:, 1], n_l),
                "incident": np.repeat(self.light_dirs, n_c, axis=0),
                "outgoing": np.tile(self.camera_dirs(side), (n_l, 1))}

    @property
    def n_lights(self) -> int:
        return len(self.light_elevation_deg) * len(self.light_azimuth_deg)

    @property
    def n_cameras(self) -> int:
        return len(self.camera_elevation_deg) * len(self.camera_azimuth_deg)

    def __len__(self) -> int:
        """Rows per side."""
        return self.n_lights * self.n_cameras

    def to_dict(self) -> dict:
        """JSON-ready description (for sidecar files)."""
        out = {"name": self.name, "description": self.description}
        out.update({axis: getattr(self, axis).tolist() for axis in AXES})
        return out


def _outer(outer: np.ndarray, inner: np.ndarray) -> np.ndarray:
    """All pairs, ``outer`` varying slowest: (len(outer) * len(inner), 2)."""
    o, i = np.meshgrid(outer, inner, indexing="ij")
    return np.stack([o.ravel(), i.ravel()], axis=-1)


def builtin_presets() -> list[str]:
    """Names of the presets shipped in ``sim/presets/``."""
    return sorted(p.name[:-5] for p in _preset_dir().iterdir() if p.name.endswith(".json"))


def _preset_dir():
    return resources.files("sim").joinpath("presets")


def load_preset(name_or_path) -> Preset:
    """Read a preset by built-in name (``"ogm3"``) or from a JSON file path.

    Raises
    ------
    InputError
        Unknown name, unreadable file, or an axis that is missing, empty, not numeric,
        repeated, or outside its range (elevations in (0, 90], azimuths in [0, 360)).
    """
    text_name = str(name_or_path)
    builtin = _preset_dir().joinpath(f"{text_name}.json")
    if not text_name.endswith(".json") and builtin.is_file():
        source, text = f"preset {text_name}", builtin.read_text(encoding="utf-8")
    else:
        path = Path(text_name)
        if not path.is_file():
            raise InputError(f"no such preset {text_name!r} (built-in: {', '.join(builtin_presets())}; "
                             f"or give a .json file)", section="--preset")
        source, text = str(path), path.read_text(encoding="utf-8")
    try:
        data = json.loads(text)
    except json.JSONDecodeError as exc:
        raise InputError(f"not valid JSON: {exc.msg}", file=source, line=exc.lineno) from exc
    if not isinstance(data, dict):
        raise InputError("a preset is a JSON object with the four axes", file=source)
    axes = {axis: _axis(data, axis, source) for axis in AXES}
    return Preset(name=str(data.get("name", Path(text_name).stem)), description=str(data.get("description", "")),
                  source=source, **axes)


def _axis(data: dict, axis: str, source: str) -> np.ndarray:
    """One axis of a preset as a float array, validated."""
    if axis not in data:
        raise InputError("missing axis", file=source, section=axis)
    spec = data[axis]
    try:
        if isinstance(spec, dict):
            start, stop, step = (float(spec[k]) for k in ("start", "stop", "step"))
        else:
            values = np.asarray(spec, dtype=float).ravel()
    except (KeyError, TypeError, ValueError) as exc:
        raise InputError('an axis is a list of numbers or {"start": a, "stop": b, "step": h}',
                         file=source, section=axis) from exc
    if isinstance(spec, dict):
        if not step > 0:
            raise InputError("step must be positive", file=source, section=axis)
        # inclusive range; the tolerance keeps ``stop`` when (stop - start) / step is integral
        values = start + step * np.arange(max(int(np.floor((stop - start) / step + 1e-9)) + 1, 0))
    if values.size == 0:
        raise InputError("axis is empty", file=source, section=axis)
    if len(np.unique(values)) != values.size:
        raise InputError("axis repeats a value", file=source, section=axis)
    if axis.endswith("elevation_deg") and not np.all((values > 0) & (values <= 90)):
        raise InputError("elevations must lie in (0, 90] degrees", file=source, section=axis)
    if axis.endswith("azimuth_deg") and not np.all((values >= 0) & (values < 360)):
        raise InputError("azimuths must lie in [0, 360) degrees", file=source, section=axis)
    return values
