"""Keep the arm's links off the bins along the moves of a pick that run near them.

The planning scene (:mod:`rgbsq.grasping.planning_scene`) checks the gripper and a box for the
wrist flange at the grasp and along its approach and lift; the rest of the arm is not in it.
Near the wall of the source bin on the robot's side, or with a tilted approach, wrist 1 or the
forearm can meet the wall on the way down: in the simulated cell the arm then stops short of
the grasp ("goal missed" on the descent, wrist_1_link against the source bin), and the same
grasp, planned again from the same image, stopped it again (four times in a row in one
in-process scene). This module checks the straight moves near the bins against the walls of
both bins, with the arm links' own cylinders (:data:`rgbsq.robot.urdf.ARM_CYLINDERS`, placed by
the analytic forward kinematics, :func:`rgbsq.robot.surface.per_link_surface_points`), so
:func:`rgbsq.cell.sequence.plan_pick` can refuse such a grasp before the arm moves and the
controller takes the next one.

Points on the link surfaces are tested against each wall box grown by ``margin`` on every
side; with points ``spacing`` apart and ``2 * margin + wall thickness`` above ``spacing`` (5 mm,
1 cm walls and 15 mm by default), a surface crossing a wall leaves a point inside its grown
box. ``rgbsq bench sim --json`` reports its time per pick (``pick_arm_check_ms``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from rgbsq.errors import InvalidInputError
from rgbsq.grasping.types import BinGeometry
from rgbsq.robot.surface import per_link_surface_points
from rgbsq.sim.config import BinConfig, CellConfig

#: links checked: the forearm reaches lowest of the long links (the elbow-up branches of
#: :mod:`rgbsq.cell.sequence` keep the upper arm high), the gripper is the planning scene's
ARM_LINKS: tuple[str, ...] = (
    "forearm_link",
    "wrist_1_link",
    "wrist_2_link",
    "wrist_3_link",
)


@dataclass(frozen=True)
class WallBox:
    """One bin wall: name (e.g. ``source_bin/wall_y-``), full size (3,) [m], T_world_box (4, 4)."""

    name: str
    size: tuple[float, float, float]
    T_world_box: np.ndarray


@dataclass(frozen=True)
class ArmContact:
    """The first arm point found inside a grown wall box: link, wall, waypoint index."""

    link: str
    wall: str
    waypoint: int


def _walls(prefix: str, b: BinConfig) -> list[WallBox]:
    """The walls of bin ``b`` (the planning scene's bin boxes without the floor)."""
    boxes = BinGeometry(b.T_world_bin, inner_size=b.inner_size, wall_thickness=b.wall).boxes()
    return [
        WallBox(f"{prefix}/{name.split('/', 1)[1]}", tuple(float(v) for v in size), T)
        for name, size, T in boxes
        if name != "bin/floor"
    ]


def bin_walls(cell: CellConfig) -> list[WallBox]:
    """The four walls of the source and of the target bin (world frame)."""
    return _walls("source_bin", cell.source_bin) + _walls("target_bin", cell.target_bin)


def first_arm_contact(
    q_path: npt.ArrayLike,
    T_world_base: npt.ArrayLike,
    walls: list[WallBox],
    margin: float = 0.005,
    spacing: float = 0.015,
    links: tuple[str, ...] = ARM_LINKS,
) -> ArmContact | None:
    """The first waypoint of ``q_path`` (M, 6) [rad] at which a point of ``links`` lies within
    ``margin`` [m] of one of ``walls`` (None: the path is clear); ``T_world_base`` (4, 4)."""
    q = np.asarray(q_path, dtype=float).reshape(-1, 6)
    if margin < 0 or spacing <= 0:
        raise InvalidInputError(f"margin must be >= 0 and spacing > 0 m, got {margin}, {spacing}")
    if len(q) == 0 or not walls:
        return None
    T = np.asarray(T_world_base, dtype=float)
    per_link = per_link_surface_points(q, links, spacing)  # (M, n_k, 3) each
    counts = np.cumsum([p.shape[1] for p in per_link])
    P = np.concatenate(per_link, axis=1) @ T[:3, :3].T + T[:3, 3]  # (M, N, 3) world
    hits = np.zeros(P.shape[:2], dtype=int)  # wall index + 1 of each point, 0 = clear
    for k, wall in enumerate(walls):
        R, t = wall.T_world_box[:3, :3], wall.T_world_box[:3, 3]
        local = (P - t) @ R
        inside = np.all(np.abs(local) <= np.asarray(wall.size) / 2 + margin, axis=-1)
        hits = np.where((hits == 0) & inside, k + 1, hits)
    touched = np.flatnonzero(hits.any(axis=1))
    if not len(touched):
        return None
    m = int(touched[0])
    j = int(np.flatnonzero(hits[m])[0])
    link = links[int(np.searchsorted(counts, j, side="right"))]
    return ArmContact(link, walls[hits[m, j] - 1].name, m)


def waypoints(positions: np.ndarray, n: int = 10) -> np.ndarray:
    """Up to ``n`` joint samples (k, 6) spread evenly over ``positions`` (M, 6), ends included."""
    pos = np.asarray(positions, dtype=float).reshape(-1, 6)
    if len(pos) <= n:
        return pos
    return pos[np.unique(np.linspace(0, len(pos) - 1, n).round().astype(int))]
