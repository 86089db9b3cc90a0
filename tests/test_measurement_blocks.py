"""A Klems measurement holds every block its file has (front and back, T and R), each on the same lights.

The Mecho 6216 file's four blocks differ face to face (hemispherical R at normal incidence 0.40 front, 0.22 back;
T 0.018 and 0.011): read as its own block, each keeps its own values; the back blocks' lights, in the turned-over
frame, are the front's directions.
"""

from __future__ import annotations

import numpy as np
import pytest

from helpers import MECHO, SATINE, SHARED_DATA


@pytest.fixture(scope="module")
def mecho():
    from weave_sim.twin.measurement import load_measurement

    return load_measurement(SHARED_DATA / MECHO, incidence_max_deg=50.0)


def test01_every_block_is_read_with_its_face_on_the_same_lights(mecho):
    """Four blocks in BLOCKS order, each a SideData of its face; the front's are still ``transmission``,
    ``reflection`` and ``side("T"|"R")``. Each block has every light's 145 points, and a back block's incident
    directions are its lights' directions (the turned-over frame has the front's set); its straight-through (T) or
    mirror (R) patch lies where the turned frame puts it. Fails if the back blocks were indexed by patch number
    (patch (theta, phi) of the back is the front's (theta, -phi): 0.35 apart on the 10 deg ring)."""
    from weave_sim.twin.measurement import BLOCKS, block_name

    assert tuple(mecho.blocks) == BLOCKS == ("front T", "front R", "back T", "back R")
    assert mecho.side("T") is mecho.transmission is mecho.blocks["front T"]
    assert mecho.side("R") is mecho.reflection is mecho.side("front R")
    assert [b.face for b in mecho.blocks.values()] == ["front", "front", "back", "back"]
    with pytest.raises(ValueError, match="unknown block"):
        block_name("top T")
    for name, side in mecho.blocks.items():
        assert np.array_equal(np.bincount(side.light_index, minlength=len(mecho.lights)),
                              np.full(len(mecho.lights), 145)), name
        np.testing.assert_allclose(side.data.incident, mecho.lights[side.light_index], atol=1e-12)
        diagonal = side.data.meta["diagonal"]
        light, camera = mecho.lights[side.light_index[diagonal]], side.cameras[side.camera_index[diagonal]]
        expected = -light if name.endswith("T") else light * np.array([-1.0, -1.0, 1.0])
        np.testing.assert_allclose(camera, expected, atol=1e-12)
        assert np.all(side.ballistic_weight[~diagonal] == 0) and (np.all(side.ballistic_weight[diagonal] > 0)
                                                                  == name.endswith("T"))
    back = mecho.side("back T")
    ring = np.flatnonzero(np.isclose(mecho.incidence_deg, 10.0))
    by_patch = np.searchsorted(np.unique(back.data.meta["incident_patch"]), back.data.meta["incident_patch"])
    assert np.any(by_patch[np.isin(back.light_index, ring)] != back.light_index[np.isin(back.light_index, ring)])


def test02_each_block_keeps_its_own_hemispherical_values(mecho):
    """Hemispherical T and R at normal incidence per block: the file's own figures (front R 0.401, back R 0.218,
    front T 0.0179, back T 0.0107; sums of the matrix columns, 4 digits)."""
    normal = int(np.argmin(mecho.incidence_deg))
    found = {name: mecho.hemispherical(side.data.value, name)[normal] for name, side in mecho.blocks.items()}
    assert found == pytest.approx({"front T": 0.01788, "front R": 0.4006, "back T": 0.01067, "back R": 0.2178},
                                  rel=5e-4)
    assert mecho.hemispherical(mecho.transmission.data.value, "T")[normal] == found["front T"]


def test03_model_blocks_are_named_per_block():
    """The Satiné's four blocks are all models (straight-through plus uniform diffuse); the measured Mecho's none."""
    from weave_sim.twin.measurement import load_measurement

    satine = load_measurement(SHARED_DATA / SATINE, incidence_max_deg=40.0)
    assert satine.model_blocks == ("front T", "front R", "back T", "back R") and satine.model_sides == ("T", "R")
