"""Which drop spot of the target bin the next object goes to.

The drop spots (:func:`rgbsq.cell.sequence.place_spots`) are used in their order while some are
still empty; after that, cycling through them again dropped an object on whatever stood at the
spot. Measured in `ideal` runs: a bottle lifted by its cap was set down upright in a corner, and
the object dropped there nine picks later (another bottle, a pillow) came to rest on top of it,
its centre 20 cm above the floor (above the rim: counted outside the bin). The ledger keeps an
estimate of how high the objects dropped at each spot reach and sends the next one to the spot
with the least; ties go in the spots' order, so the first round of spots is unchanged.

The height of a dropped object is estimated from its SQ at the grasp (the camera sees the
source bin only): the SQ's vertical extent there, or, when the SQ's bottom lies more than
``FLOOR_GAP_M`` above the source bin floor, its top's height above that floor (a fit may show
only the top of an object that stands on the floor, such as a bottle's cap). Grasps are near
top-down (they rank first) and the place keeps the grasp's orientation or turns it top-down,
so the vertical extent at the grasp stands for the one at the release. An object that tips
over after its release makes the estimate too high: the spot is then avoided longer than
needed.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from rgbsq.errors import InvalidInputError

#: an SQ whose bottom is this far above the source bin floor may be the top of a standing object
FLOOR_GAP_M = 0.02
#: height counted for an object whose SQ is not known [m]
UNKNOWN_HEIGHT_M = 0.10


def dropped_height(
    centre_world: Sequence[float] | None,
    rotation_world: np.ndarray | None,
    scales: Sequence[float] | None,
    floor_z: float,
) -> float:
    """Estimated height [m] of the grasped object once dropped, from its SQ at the grasp:
    centre (3,) [m] and rotation (3, 3) in the world, semi-axes ``scales`` (3,) [m], and the
    world z of the source bin floor [m]. Any of them None: :data:`UNKNOWN_HEIGHT_M`."""
    if centre_world is None or rotation_world is None or scales is None:
        return UNKNOWN_HEIGHT_M
    c = np.asarray(centre_world, dtype=float).reshape(3)
    R = np.asarray(rotation_world, dtype=float).reshape(3, 3)
    a = np.asarray(scales, dtype=float).reshape(3)
    if not (np.all(np.isfinite(c)) and np.all(np.isfinite(R)) and np.all(np.isfinite(a))):
        return UNKNOWN_HEIGHT_M
    half_z = float(np.abs(R[2]) @ np.abs(a))  # the SQ's bounding box along the world z
    bottom, top = c[2] - half_z, c[2] + half_z
    if bottom - float(floor_z) > FLOOR_GAP_M:
        return max(2.0 * half_z, top - float(floor_z))
    return 2.0 * half_z


class DropSpotLedger:
    """Estimated stack height at each drop spot, and the spot the next object goes to.

    Args:
        spots: (n, 3) drop spots [m, world] in the order they are used
            (:func:`rgbsq.cell.sequence.place_spots`).
    """

    def __init__(self, spots: np.ndarray) -> None:
        spots = np.asarray(spots, dtype=float)
        if spots.ndim != 2 or spots.shape[1] != 3 or len(spots) == 0:
            raise InvalidInputError(f"spots must be (n, 3) with n >= 1, got {spots.shape}")
        self.spots = spots
        self.heights = np.zeros(len(spots))

    def next_slot(self) -> int:
        """Index of the spot with the lowest estimated stack (the first of equal ones)."""
        return int(np.argmin(self.heights))

    def record(self, place_xy: Sequence[float], height: float) -> int:
        """An object was dropped over ``place_xy`` (2,) [m, world] and stayed in the bin: add
        its estimated ``height`` [m] to the nearest spot (a plan may have placed it at another
        spot than asked, e.g. the bin centre); returns that spot's index."""
        xy = np.asarray(place_xy, dtype=float).reshape(-1)[:2]
        slot = int(np.argmin(np.linalg.norm(self.spots[:, :2] - xy, axis=1)))
        self.heights[slot] += max(0.0, float(height))
        return slot
