"""The arm motion of a wall push (:mod:`rgbsq.grasping.push`) as a :class:`PickPlan`.

Order: close the fingers → joint move to ``above`` (straight above the pre-push pose at
``safe_height``) → straight down to ``pregrasp`` (``standoff`` back along the approach) → slow
straight descent onto the object's top (``contact``) → slow straight drag to ``end`` → slow
straight rise to ``raise`` (``safe_height``) → joint move home, out of the camera's view →
open. All poses near the bin use one IK branch (within ``branch_tol_rad`` of ``above``), as a
pick does.

Step names differ from a pick's ("close_fingers", "raise") so that executors do not check for
a held object.
"""

from __future__ import annotations

import numpy as np

from rgbsq.cell.config import PickConfig
from rgbsq.cell.sequence import (
    _FLIP_Z,
    PickPlan,
    Step,
    UnreachableGraspError,
    _near,
    _near_elbow_up,
    _raised,
    straight_line,
)
from rgbsq.geometry.transforms import invert_transform
from rgbsq.grasping.push import PushCandidate
from rgbsq.robot import gripper as grp
from rgbsq.robot.trajectory import JointLimits, plan_point_to_point
from rgbsq.sim.config import CellConfig

#: pose names of a push plan, in order
PUSH_POSE_NAMES = ("above", "pregrasp", "contact", "end", "raise")


def _push_joints(
    poses: dict[str, np.ndarray], q_ref: np.ndarray, T_base_world: np.ndarray, cfg: PickConfig
) -> dict[str, np.ndarray]:
    """Joints of the push ``poses`` on the elbow-up branch nearest ``q_ref`` (6,) [rad] at
    ``above``, every later pose within ``branch_tol_rad`` of it; raises UnreachableGraspError."""
    start = poses["contact"]
    q_above = _near_elbow_up(T_base_world @ poses["above"], q_ref)
    if q_above is None:
        raise UnreachableGraspError("pregrasp", f"push start {start[:3, 3].round(3)} unreachable")
    joints = {"above": q_above}
    for name in PUSH_POSE_NAMES[1:]:
        q = _near(T_base_world @ poses[name], q_above)
        if q is None:
            raise UnreachableGraspError(
                name, f"push {name} at {poses[name][:3, 3].round(3)} m unreachable"
            )
        if float(np.max(np.abs(q - q_above))) > cfg.branch_tol_rad:
            raise UnreachableGraspError(name, f"push {name} needs a different IK branch")
        joints[name] = q
    return joints


def plan_push_motion(
    push: PushCandidate, q_current: np.ndarray, cell: CellConfig, cfg: PickConfig | None = None
) -> PickPlan:
    """Joint-space plan of ``push`` from ``q_current`` (6,) [rad]; raises UnreachableGraspError.

    The branch is sought near ``q_current`` and near ``cfg.home``, each for the push as planned
    and turned by π about its approach (the closed fingers are symmetric about it, so the
    push and its collision checks are the same); the one whose ``above`` joints lie nearest
    ``q_current`` is kept. After a place the wrist can be turned over (wrist 2 at +π/2), and
    from there a drag away from a wall needed another branch part-way: such a push was
    refused round after round, with the arm not moving, until the run stopped with the
    object left (two ideal runs, a cup against a wall; README, "Pushes after a place").
    """
    cfg = cfg or PickConfig()
    q0 = np.asarray(q_current, dtype=float)
    T_base_world = invert_transform(np.asarray(cell.T_world_base, dtype=float))
    start, end = push.T_world_start, push.T_world_end
    pre = start.copy()
    pre[:3, 3] -= cfg.standoff * start[:3, 2]  # back along the approach, as the push was checked
    planned = {
        "above": _raised(pre, cfg.safe_height),
        "pregrasp": pre,
        "contact": start,
        "end": end,
        "raise": _raised(end, cfg.safe_height),
    }
    home = np.asarray(cfg.home, dtype=float)
    options, errors = [], []
    for flipped in (False, True):
        candidate = {k: T @ _FLIP_Z for k, T in planned.items()} if flipped else planned
        for q_ref in (q0, home):
            try:
                found = _push_joints(candidate, q_ref, T_base_world, cfg)
            except UnreachableGraspError as error:
                errors.append(error)
                continue
            options.append((float(np.max(np.abs(found["above"] - q0))), flipped, candidate, found))
    if not options:
        raise UnreachableGraspError(errors[0].reason, "; ".join(dict.fromkeys(map(str, errors))))
    _, flipped, poses, joints = min(options, key=lambda o: o[0])
    q_above = joints["above"]
    free = JointLimits().scaled(cfg.velocity_scale, cfg.acceleration_scale)
    slow = JointLimits().scaled(
        min(cfg.approach_velocity_scale, cfg.velocity_scale), cfg.acceleration_scale
    )

    def line(name: str, a: str, b: str, limits: JointLimits) -> Step:
        traj = straight_line(
            T_base_world @ poses[a], T_base_world @ poses[b], joints[a], joints[b], limits,
            cfg.trajectory_dt,
        )  # fmt: skip
        return Step(name, "arm", traj)

    steps = [
        Step("close_fingers", "gripper", knuckle=float(grp.KNUCKLE_MAX_RAD)),
        Step("approach", "arm", plan_point_to_point(q0, q_above, free, dt=cfg.trajectory_dt)),
    ]
    if np.linalg.norm(poses["above"][:3, 3] - pre[:3, 3]) > 1e-3:
        steps.append(line("down", "above", "pregrasp", free))
    steps += [
        line("descend", "pregrasp", "contact", slow),
        line("drag", "contact", "end", slow),
        line("raise", "end", "raise", slow),
        Step(
            "home", "arm", plan_point_to_point(joints["raise"], home, free, dt=cfg.trajectory_dt)
        ),
        Step("open", "gripper", knuckle=0.0),
    ]
    return PickPlan(poses, joints, flipped, tuple(steps))
