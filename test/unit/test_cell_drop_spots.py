"""Drop spot choice: the first round of spots in order, then the spot with the lowest stack."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from rgbsq.cell import PickConfig, place_spots
from rgbsq.cell.drop_spots import UNKNOWN_HEIGHT_M, DropSpotLedger, dropped_height
from rgbsq.errors import InvalidInputError
from rgbsq.sim.config import CellConfig

FLOOR_Z = 0.01


def test_dropped_height_follows_the_sq_and_reaches_down_for_a_fitted_top():
    lying = dropped_height([0.4, -0.2, FLOOR_Z + 0.03], np.eye(3), [0.08, 0.03, 0.03], FLOOR_Z)
    assert lying == pytest.approx(0.06)
    R_up = Rotation.from_rotvec([0.0, np.pi / 2, 0.0]).as_matrix()  # long axis vertical
    standing = dropped_height([0.4, -0.2, FLOOR_Z + 0.08], R_up, [0.08, 0.03, 0.03], FLOOR_Z)
    assert standing == pytest.approx(0.16)
    # a standing bottle fitted as its cap only: a 12 mm disc 15-16 cm above the floor
    cap = dropped_height([0.4, -0.2, FLOOR_Z + 0.155], np.eye(3), [0.012, 0.012, 0.004], FLOOR_Z)
    assert cap == pytest.approx(0.159)
    assert dropped_height(None, None, None, FLOOR_Z) == UNKNOWN_HEIGHT_M
    assert dropped_height([0, 0, np.nan], np.eye(3), [0.02] * 3, FLOOR_Z) == UNKNOWN_HEIGHT_M


def test_ledger_uses_each_spot_once_in_order_then_avoids_the_tall_stack():
    spots = place_spots(CellConfig(), PickConfig())
    ledger = DropSpotLedger(spots)
    heights = [0.05, 0.16, 0.04, 0.06, 0.03, 0.05, 0.07, 0.04, 0.06]  # a bottle upright at 1
    for k, h in enumerate(heights):
        assert ledger.next_slot() == k  # the first round: unchanged order
        assert ledger.record(spots[k, :2] + [0.004, -0.003], h) == k
    later = []
    for _ in range(8):
        slot = ledger.next_slot()
        later.append(slot)
        ledger.record(spots[slot, :2], 0.05)
    assert 1 not in later  # cycling would have dropped the 11th object on the bottle
    assert later[0] == 4  # the lowest stack first
    assert ledger.heights.max() == pytest.approx(0.16)


def test_ledger_counts_an_object_where_the_plan_put_it():
    spots = place_spots(CellConfig(), PickConfig())
    ledger = DropSpotLedger(spots)
    centre = CellConfig().target_bin.T_world_bin[:2, 3]
    # asked for spot 3, placed at the bin centre (the transfer to spot 3 swung too far)
    assert ledger.record(centre, 0.1) == 0
    assert ledger.next_slot() == 1
    with pytest.raises(InvalidInputError):
        DropSpotLedger(np.zeros((0, 3)))
