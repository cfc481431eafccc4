"""Parameters of one pick-and-place sequence (lengths [m], scales in (0, 1], knuckle [rad])."""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields

import numpy as np

from rgbsq.errors import ConfigError
from rgbsq.robot import gripper as grp
from rgbsq.robot.ur5e import Q_HOME


def _check(obj: object, name: str, lo: float, hi: float) -> None:
    value = getattr(obj, name)
    if not isinstance(value, int | float) or not math.isfinite(value) or not lo <= value <= hi:
        raise ConfigError(f"PickConfig.{name} must be a number in [{lo}, {hi}], got {value!r}")


@dataclass(frozen=True)
class PickConfig:
    """Every tunable of a pick (see params/cell_controller.yaml for the same names).

    standoff: pre-grasp distance along -approach from the grasp pose [m].
    lift: least height the TCP rises along world +z after closing [m].
    safe_height: world z of the TCP [m] (table top = 0) at the waypoint above the pre-grasp and
        at the end of the lift, clearly above the bin walls (0.16 m): only straight vertical
        lines run below it near the source bin.
    transfer_height: TCP height above the target bin floor while carrying the object [m].
    place_height: TCP height above the target bin floor where the gripper opens [m].
    place_columns, place_rows: the drop spots, a grid over the target bin (columns along the
        bin's x, rows along its y); each pick of a run takes the next spot (1, 1: always the
        centre, where a pile of placed objects soon stands above the rim).
    place_spread: the grid spans this fraction of the bin's inner length and width.
    velocity_scale, acceleration_scale: fraction of the UR5e limits for free moves.
    approach_velocity_scale: fraction of the velocity limit for descend / lift / lower moves.
    trajectory_dt: sample step of the trajectories sent to the controller [s].
    branch_tol_rad: max joint change allowed between pre-grasp, grasp and lift (one IK branch).
    open_margin: extra opening added to the planner's width before closing [m].
    min_held_gap: after closing, a gap above this means something is held [m].
    grip_force, grip_speed: closing force [N] and per-finger speed [m/s].
    home: (6,) joint angles of the home pose [rad] (start and end of a run).
    arm_wall_margin: on the straight moves near the bins, the forearm and the three wrist links
        stay this far from the bin walls [m], or the grasp is unreachable
        (:mod:`rgbsq.cell.arm_clearance`).
    """

    standoff: float = 0.10
    lift: float = 0.15
    safe_height: float = 0.30
    transfer_height: float = 0.32
    place_height: float = 0.20
    place_columns: int = 3
    place_rows: int = 3
    place_spread: float = 0.5
    velocity_scale: float = 0.6
    acceleration_scale: float = 0.6
    approach_velocity_scale: float = 0.2
    trajectory_dt: float = 0.02
    branch_tol_rad: float = 1.0
    open_margin: float = 0.0
    min_held_gap: float = 0.004
    grip_force: float = 100.0
    grip_speed: float = 0.10
    home: tuple[float, ...] = field(default_factory=lambda: tuple(float(v) for v in Q_HOME))
    arm_wall_margin: float = 0.005

    def __post_init__(self) -> None:
        _check(self, "standoff", 0.0, 0.5)
        _check(self, "lift", 0.0, 0.5)
        _check(self, "safe_height", 0.0, 1.0)
        _check(self, "transfer_height", 0.05, 1.0)
        _check(self, "place_height", 0.0, 1.0)
        if self.place_height > self.transfer_height:
            raise ConfigError(
                f"place_height ({self.place_height}) must not exceed transfer_height "
                f"({self.transfer_height})"
            )
        for name in ("place_columns", "place_rows"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or not 1 <= value <= 10:
                raise ConfigError(f"PickConfig.{name} must be an int in [1, 10], got {value!r}")
        _check(self, "place_spread", 0.0, 0.9)
        for name in ("velocity_scale", "acceleration_scale", "approach_velocity_scale"):
            _check(self, name, 1e-3, 1.0)
        _check(self, "trajectory_dt", 1e-3, 0.1)
        _check(self, "branch_tol_rad", 0.01, math.pi)
        _check(self, "open_margin", 0.0, grp.GAP_MAX_M)
        _check(self, "min_held_gap", 0.0, grp.GAP_MAX_M)
        _check(self, "grip_force", grp.FORCE_MIN_N, grp.FORCE_MAX_N)
        _check(self, "grip_speed", grp.SPEED_MIN_MPS, grp.SPEED_MAX_MPS)
        _check(self, "arm_wall_margin", 0.0, 0.05)
        home = np.asarray(self.home, dtype=float)
        if home.shape != (6,) or not np.all(np.isfinite(home)):
            raise ConfigError(f"PickConfig.home must be 6 finite joint angles, got {self.home!r}")
        object.__setattr__(self, "home", tuple(float(v) for v in home))

    @classmethod
    def field_names(cls) -> tuple[str, ...]:
        return tuple(f.name for f in fields(cls))
