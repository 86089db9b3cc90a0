"""Presets: the OGM-3 table of docs/formats.md, row order, directions, and bad preset files."""

from __future__ import annotations

import json

import numpy as np
import pytest

from sim.presets import builtin_presets, load_preset
from weave.errors import InputError
from weave.frame import angles, direction


@pytest.fixture(scope="module")
def ogm3():
    return load_preset("ogm3")


def test_ogm3_axes_are_spec_table(ogm3):
    np.testing.assert_array_equal(ogm3.camera_elevation_deg, np.arange(10, 89, 2))
    np.testing.assert_array_equal(ogm3.camera_azimuth_deg, [0])
    np.testing.assert_array_equal(ogm3.light_elevation_deg, [40, 50, 60, 70])
    np.testing.assert_array_equal(ogm3.light_azimuth_deg, np.arange(0, 331, 30))
    assert (len(ogm3), ogm3.n_lights, ogm3.n_cameras) == (1920, 48, 40)
    assert "ogm3" in builtin_presets()


def test_row_order_light_elevation_then_azimuth(ogm3):
    lights, cams = ogm3.light_angles, ogm3.camera_angles
    assert lights[:3].tolist() == [[40, 0], [40, 30], [40, 60]]
    assert lights[12].tolist() == [50, 0] and lights[-1].tolist() == [70, 330]
    assert cams[:2].tolist() == [[10, 0], [12, 0]] and cams[-1].tolist() == [88, 0]


def test_directions_are_unit_vectors_on_the_right_side(ogm3):
    back, front = ogm3.camera_dirs("T"), ogm3.camera_dirs("R")
    for v in (ogm3.light_dirs, back, front):
        np.testing.assert_allclose(np.linalg.norm(v, axis=1), 1.0, atol=1e-12)
    assert np.all(ogm3.light_dirs[:, 2] > 0) and np.all(back[:, 2] < 0) and np.all(front[:, 2] > 0)
    np.testing.assert_allclose(back[:, :2], front[:, :2])  # same elevation and azimuth, other side
    el, az, is_back = angles(back)
    np.testing.assert_allclose(el, ogm3.camera_angles[:, 0])
    assert np.all(is_back)
    np.testing.assert_allclose(ogm3.light_dirs, direction(ogm3.light_angles[:, 0], ogm3.light_angles[:, 1]))


def test_preset_from_a_file_with_lists(tmp_path):
    path = tmp_path / "tiny.json"
    path.write_text(json.dumps({"name": "tiny", "light_elevation_deg": [45], "light_azimuth_deg": [0, 90],
                                "camera_elevation_deg": [30, 60], "camera_azimuth_deg": [0, 180]}))
    p = load_preset(path)
    assert (p.name, len(p)) == ("tiny", 8)
    assert p.camera_angles.tolist() == [[30, 0], [30, 180], [60, 0], [60, 180]]


@pytest.mark.parametrize("change, section", [
    ({"light_elevation_deg": [0, 40]}, "light_elevation_deg"),
    ({"camera_azimuth_deg": [360]}, "camera_azimuth_deg"),
    ({"light_azimuth_deg": []}, "light_azimuth_deg"),
    ({"light_azimuth_deg": [0, 0]}, "light_azimuth_deg"),
    ({"camera_elevation_deg": {"start": 10, "stop": 20, "step": 0}}, "camera_elevation_deg"),
    ({"camera_elevation_deg": {"start": 10}}, "camera_elevation_deg"),
    ({"camera_elevation_deg": "ten"}, "camera_elevation_deg"),
])
def test_bad_preset_names_the_axis(tmp_path, change, section):
    data = {"light_elevation_deg": [45], "light_azimuth_deg": [0], "camera_elevation_deg": [30],
            "camera_azimuth_deg": [0], **change}
    path = tmp_path / "bad.json"
    path.write_text(json.dumps(data))
    with pytest.raises(InputError) as err:
        load_preset(path)
    assert err.value.section == section and err.value.file == str(path)


def test_unknown_preset_and_bad_json(tmp_path):
    with pytest.raises(InputError, match="no such preset"):
        load_preset("ogm99")
    path = tmp_path / "broken.json"
    path.write_text('{"light_elevation_deg": [45],\n oops}')
    with pytest.raises(InputError) as err:
        load_preset(path)
    assert err.value.line == 2
