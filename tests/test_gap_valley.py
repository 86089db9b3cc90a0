"""The gaps along the straight-through valley (weave_sim.twin.gap_valley): the ride between its nodes, and the
stage on a measurement whose straight-through points the gaps alone cannot fit at every optical depth."""

import numpy as np
from helpers import SAMPLES

from weave_sim.twin.gap_valley import GapValley
from weave_sim.twin.parameters import PARAMETERS, Coordinates, draft_values


def test_the_ride_interpolates_the_gaps_between_the_nodes_and_holds_them_beyond():
    valley = GapValley(depth=1, gaps=[0, 2], nodes=np.array([0.4, 0.6, 1.0]),
                       values=np.array([[0.9, 0.1], [0.5, 0.3], [0.1, 0.7]]), geometry=np.array([0.2, 1.0, 0.2, 0.5]))
    np.testing.assert_allclose(valley.ride([0.0, 0.5, 0.0, 0.25]), [0.7, 0.5, 0.2, 0.25])
    np.testing.assert_allclose(valley.ride([0.0, 0.8, 0.0, 0.25]), [0.3, 0.8, 0.5, 0.25])
    # below the lowest node (yarns too clear for any gaps) and above the highest: the end node's gaps
    np.testing.assert_allclose(valley.ride([0.0, 0.1, 0.0, 0.0]), [0.9, 0.1, 0.1, 0.0])
    np.testing.assert_allclose(valley.ride([0.0, 1.0, 0.0, 0.0]), [0.1, 1.0, 0.7, 0.0])
    x = np.array([0.0, 0.5, 0.0, 0.25])
    valley.ride(x)
    assert x[0] == 0.0  # a copy


def test_the_valley_table_gives_physical_values_at_each_node():
    from weave.wif import read_wif

    draft = read_wif(SAMPLES / "plain.wif")
    coords = Coordinates([PARAMETERS[n] for n in ("cover_warp", "sigma_t", "albedo")], draft_values(draft), draft)
    valley = GapValley(depth=1, gaps=[0], nodes=np.array([0.5, 1.0]), values=np.array([[0.4], [0.2]]),
                       geometry=np.array([0.2, 1.0, 0.5]))
    table = valley.table(coords)
    assert set(table) == {"optical_depth", "sigma_t", "cover_warp"}
    cover = PARAMETERS["cover_warp"]
    np.testing.assert_allclose(table["cover_warp"], [cover.from_unit(0.4), cover.from_unit(0.2)])
    np.testing.assert_allclose(table["optical_depth"], [coords.depth.from_unit(0.5), coords.depth.from_unit(1.0)])
    for depth, sigma, c in zip(table["optical_depth"], table["sigma_t"], table["cover_warp"]):
        values = {**coords.base, "cover_warp": c}
        assert sigma == min(max(depth / coords.thickness(values), PARAMETERS["sigma_t"].lower),
                            PARAMETERS["sigma_t"].upper)
