"""The pick-and-place sequence of one grasp: poses, one consistent IK branch, ruckig moves.

Order: open to the grasp width → joint move to ``above`` (the TCP straight above the pre-grasp at
``safe_height``, clear of the bin walls) → straight down to the pre-grasp (``standoff`` along
-approach) → straight descent to the grasp → close → straight lift (world +z) to ``safe_height``
(at least ``lift``) → joint move to the transfer pose above the target bin → straight down to the
place pose → open → straight retreat up. The tool is carried turned about the base's z axis as
far as the shoulder pans, so the wrists keep their angles: keeping its world yaw instead made
wrist 3 turn as far the other way, past its limit for some runs' wrist angles, and the nearest
elbow-up solution then swung the TCP up to 1.26 m on the way. Free moves are time-optimal,
jerk-limited joint moves (:func:`rgbsq.robot.trajectory.plan_point_to_point`) between poses that
are all high above the bins; every move near the bins follows a straight TCP line
(:func:`straight_line`).

IK branches: ``above`` and ``transfer`` take the elbow-up solution (the elbow above the line
shoulder → wrist, so the upper arm stays high above the bin walls) nearest the joints before;
pre-grasp, grasp and lift take the solution nearest ``above`` and must stay within
``branch_tol_rad`` of it on every joint (no branch flip near the object); the same holds between
the transfer and the place poses. A parallel gripper is symmetric, so the grasp turned by π about
the approach is tried as well and the cheaper one kept, unless an arm link would come within
``arm_wall_margin`` of a bin wall on one of the straight moves near the bins
(:mod:`rgbsq.cell.arm_clearance`).
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np

from rgbsq.cell.arm_clearance import WallBox, bin_walls, first_arm_contact, waypoints
from rgbsq.cell.config import PickConfig
from rgbsq.errors import InvalidInputError, RgbsqError
from rgbsq.geometry.transforms import invert_transform
from rgbsq.robot import gripper as grp
from rgbsq.robot.kinematics import fk_tcp, ik_tcp, link_frames, nearest_solution
from rgbsq.robot.trajectory import JointLimits, JointTrajectory, plan_point_to_point
from rgbsq.robot.ur5e import VELOCITY_MAX
from rgbsq.sim.config import CellConfig

_FLIP_Z = np.diag([-1.0, -1.0, 1.0, 1.0])  # rotation by pi about the TCP z (approach) axis

#: the largest joint change [rad] a transfer move may take before another drop option is chosen:
#: towards the target bin's far corner, the elbow-up solution nearest the lift can turn the elbow
#: and wrist by ~2.7 rad, a swing that threw light objects out of the cell (the centre's moves
#: stay under 1.7 rad)
TRANSFER_SWING_MAX_RAD = 2.0

#: names of the arm poses of a sequence, in order
POSE_NAMES = ("above", "pregrasp", "grasp", "lift", "transfer", "place")


class UnreachableGraspError(RgbsqError):
    """No consistent IK branch reaches the poses of a pick; ``reason`` names the failing pose."""

    def __init__(self, reason: str, message: str) -> None:
        super().__init__(message)
        self.reason = reason


@dataclass(frozen=True, eq=False)
class Step:
    """One command of a pick. kind = "arm" (``trajectory`` set) or "gripper" (``knuckle`` [rad]
    set, 0 open .. 0.8 closed); ``name`` says which step it is (e.g. "descend", "close")."""

    name: str
    kind: str
    trajectory: JointTrajectory | None = None
    knuckle: float | None = None

    @property
    def duration(self) -> float:
        """Robot seconds of an arm step (0 for the gripper)."""
        return self.trajectory.duration if self.trajectory is not None else 0.0


@dataclass(frozen=True, eq=False)
class PickPlan:
    """A planned pick: TCP poses (world, (4, 4) each) and joints ((6,) [rad]) for POSE_NAMES,
    whether the grasp was turned by π about its approach, and the steps to execute in order."""

    T_world_tcp: dict[str, np.ndarray]
    joints: dict[str, np.ndarray]
    flipped: bool
    steps: tuple[Step, ...]

    @property
    def motion_s(self) -> float:
        """Sum of the arm trajectory durations [robot s]."""
        return float(sum(s.duration for s in self.steps))


def _check_pose(T: np.ndarray, name: str) -> np.ndarray:
    T = np.asarray(T, dtype=float)
    if T.shape != (4, 4) or not np.all(np.isfinite(T)):
        raise InvalidInputError(f"{name} must be a finite (4, 4) transform, got shape {T.shape}")
    R = T[:3, :3]
    if np.abs(R.T @ R - np.eye(3)).max() > 1e-5 or abs(np.linalg.det(R) - 1.0) > 1e-5:
        raise InvalidInputError(f"{name} rotation is not orthonormal with det +1")
    return T


def top_down_like(T_world_tcp: np.ndarray) -> np.ndarray:
    """Rotation (3, 3) with z straight down whose x is the horizontal part of T's x axis."""
    x = np.array(T_world_tcp[:3, 0], dtype=float)
    x[2] = 0.0
    if np.linalg.norm(x) < 1e-6:
        x = np.array(T_world_tcp[:3, 1], dtype=float)
        x[2] = 0.0
    x /= np.linalg.norm(x)
    z = np.array([0.0, 0.0, -1.0])
    return np.stack([x, np.cross(z, x), z], axis=1)


def place_spots(cell: CellConfig, cfg: PickConfig) -> np.ndarray:
    """Drop spots (n, 3) on the target bin floor, world frame [m], in the order picks use them.

    A place_columns × place_rows grid spanning place_spread of the bin's inner length and width,
    ordered so that each spot is the one farthest from all spots used before it (starting at the
    one nearest the centre): consecutive objects land apart, and each spot is used again only
    after all others.
    """
    b = cell.target_bin
    lx, ly, _ = b.inner_size

    def offsets(n: int, length: float) -> np.ndarray:
        return np.linspace(-0.5, 0.5, n) * cfg.place_spread * length if n > 1 else np.zeros(1)

    xs, ys = offsets(cfg.place_columns, lx), offsets(cfg.place_rows, ly)
    grid = np.array([(x, y) for x in xs for y in ys], dtype=float).reshape(-1, 2)
    order = [int(np.argmin(np.linalg.norm(grid, axis=1)))]
    while len(order) < len(grid):
        gaps = np.linalg.norm(grid[:, None] - grid[order][None], axis=-1).min(axis=1)
        gaps[order] = -1.0
        order.append(int(np.argmax(gaps)))
    local = np.column_stack([grid[order], np.zeros(len(grid)), np.ones(len(grid))])
    return (local @ b.T_world_bin.T)[:, :3]


def base_turn(cell: CellConfig, p_world_from: np.ndarray, p_world_to: np.ndarray) -> np.ndarray:
    """Rotation (3, 3), world frame, about the robot base's z axis by the angle the shoulder
    pans from ``p_world_from`` to ``p_world_to`` ((3,) each [m]): a tool orientation carried
    along turns with the base, so its wrist keeps its joint angles."""
    T_world_base = np.asarray(cell.T_world_base, dtype=float)
    R_wb = T_world_base[:3, :3]
    a, b = (
        R_wb.T @ (np.asarray(p, float) - T_world_base[:3, 3]) for p in (p_world_from, p_world_to)
    )
    angle = np.arctan2(b[1], b[0]) - np.arctan2(a[1], a[0])
    c, s = np.cos(angle), np.sin(angle)
    Rz = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    return R_wb @ Rz @ R_wb.T


def place_poses(
    T_world_grasp: np.ndarray,
    cell: CellConfig,
    cfg: PickConfig,
    keep_orientation: bool,
    spot: np.ndarray | None = None,
    turn_with_base: bool = False,
) -> tuple[np.ndarray, np.ndarray]:
    """(T_world_transfer, T_world_place) (4, 4) each, above ``spot`` ((3,) on the target bin
    floor, world [m]; default its centre). The tool keeps the grasp's orientation
    (``keep_orientation``) or only its yaw, straight down; with ``turn_with_base`` that
    orientation is turned about the base's z axis as far as the shoulder pans from the grasp to
    the spot (:func:`base_turn`)."""
    floor = cell.target_bin.T_world_bin[:3, 3] if spot is None else np.asarray(spot, float)
    R = T_world_grasp[:3, :3] if keep_orientation else top_down_like(T_world_grasp)
    if turn_with_base:
        R = base_turn(cell, T_world_grasp[:3, 3], floor) @ R
    transfer, place = np.eye(4), np.eye(4)
    transfer[:3, :3] = place[:3, :3] = R
    transfer[:3, 3] = floor + np.array([0.0, 0.0, cfg.transfer_height])
    place[:3, 3] = floor + np.array([0.0, 0.0, cfg.place_height])
    return transfer, place


def _near(T_base_tcp: np.ndarray, q_ref: np.ndarray) -> np.ndarray | None:
    return nearest_solution(ik_tcp(T_base_tcp), q_ref)


def elbow_up(q: np.ndarray) -> np.ndarray:
    """True per joint vector (..., 6) where the elbow lies above the shoulder → wrist-1 line."""
    F = link_frames(q)
    shoulder, elbow, wrist = F[..., 1, :3, 3], F[..., 2, :3, 3], F[..., 3, :3, 3]
    u = wrist - shoulder
    v = elbow - shoulder
    along = np.sum(v * u, axis=-1, keepdims=True) / np.maximum(
        np.sum(u * u, axis=-1, keepdims=True), 1e-12
    )
    return (v - along * u)[..., 2] > 0.0


def _near_elbow_up(T_base_tcp: np.ndarray, q_ref: np.ndarray) -> np.ndarray | None:
    """The elbow-up IK solution nearest ``q_ref`` (any solution when none is elbow-up)."""
    sols = ik_tcp(T_base_tcp)
    if len(sols) == 0:
        return None
    up = sols[elbow_up(sols)]
    return nearest_solution(up if len(up) else sols, q_ref)


def _slow_limits(cfg: PickConfig) -> JointLimits:
    """Joint limits of the moves near objects (descent, lift, retreat out of the bin)."""
    return JointLimits().scaled(
        min(cfg.approach_velocity_scale, cfg.velocity_scale), cfg.acceleration_scale
    )


def _raised(T: np.ndarray, z: float) -> np.ndarray:
    out = T.copy()
    out[2, 3] = max(float(T[2, 3]), z)
    return out


def solve_branch(
    T_world_grasp: np.ndarray,
    q_current: np.ndarray,
    cell: CellConfig,
    cfg: PickConfig,
    spot: np.ndarray | None = None,
) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray]]:
    """TCP poses and joints of POSE_NAMES on one consistent branch (raises UnreachableGraspError).

    T_world_grasp: (4, 4) TCP at the grasp (z = approach); q_current: (6,) joints [rad];
    spot: (3,) drop spot on the target bin floor [m] (default, and fallback where the spot's
    poses cannot be reached or the transfer to them would turn a joint by more than
    TRANSFER_SWING_MAX_RAD: the bin centre).
    """
    T_base_world = invert_transform(np.asarray(cell.T_world_base, dtype=float))
    approach = T_world_grasp[:3, 2]
    pre = T_world_grasp.copy()
    pre[:3, 3] -= cfg.standoff * approach
    above = _raised(pre, cfg.safe_height)
    lift = T_world_grasp.copy()
    lift[2, 3] += cfg.lift
    lift = _raised(lift, cfg.safe_height)
    poses = {"above": above, "pregrasp": pre, "grasp": T_world_grasp, "lift": lift}
    joints: dict[str, np.ndarray] = {}
    q = _near_elbow_up(T_base_world @ above, q_current)
    if q is None:
        raise UnreachableGraspError("pregrasp", f"pre-grasp at {pre[:3, 3].round(3)} unreachable")
    joints["above"] = q
    for name in ("pregrasp", "grasp", "lift"):
        q_next = _near(T_base_world @ poses[name], joints["above"])
        if q_next is None:
            raise UnreachableGraspError(
                name, f"{name} at {poses[name][:3, 3].round(3)} m unreachable"
            )
        jump = float(np.max(np.abs(q_next - joints["above"])))
        if jump > cfg.branch_tol_rad:
            raise UnreachableGraspError(
                name,
                f"{name} needs a joint change of {jump:.2f} rad from the pose above it "
                f"(> branch_tol_rad {cfg.branch_tol_rad}): different IK branch",
            )
        joints[name] = q_next
    last_error, options = None, []
    spots = [None] if spot is None else [spot, None]
    orientations = ((True, True), (True, False), (False, True), (False, False))
    for spot_i, (turn, keep) in itertools.product(spots, orientations):
        transfer, place = place_poses(
            T_world_grasp, cell, cfg, keep_orientation=keep, spot=spot_i, turn_with_base=turn
        )
        q_t = _near_elbow_up(T_base_world @ transfer, joints["lift"])
        q_p = None if q_t is None else _near(T_base_world @ place, q_t)
        if q_t is None or q_p is None:
            last_error = "transfer/place pose unreachable"
            continue
        if np.max(np.abs(q_p - q_t)) > cfg.branch_tol_rad:
            last_error = "place needs a different IK branch than the transfer pose"
            continue
        swing = float(np.max(np.abs(q_t - joints["lift"])))
        options.append((swing, transfer, place, q_t, q_p))
        if swing <= TRANSFER_SWING_MAX_RAD:
            break  # the first in order: spot, then centre; turned with the base, then not;
            # grasp orientation kept, then straight down
    if not options:
        raise UnreachableGraspError("transfer", last_error or "transfer unreachable")
    # the first option in order that swings little; else the one that swings least
    small = [o for o in options if o[0] <= TRANSFER_SWING_MAX_RAD]
    _swing, transfer, place, q_t, q_p = small[0] if small else min(options, key=lambda o: o[0])
    poses.update(transfer=transfer, place=place)
    joints.update(transfer=q_t, place=q_p)
    return poses, joints


def plan_pick(
    T_world_grasp: np.ndarray,
    width: float,
    q_current: np.ndarray,
    cell: CellConfig,
    cfg: PickConfig | None = None,
    place_slot: int = 0,
) -> PickPlan:
    """Plan the whole pick of one grasp.

    T_world_grasp: (4, 4) TCP pose at the grasp in the world frame (z = approach, x = closing).
    width: finger opening before closing [m] (0 .. 0.085; plus ``cfg.open_margin``).
    q_current: (6,) current arm joints [rad], order rgbsq.robot.JOINT_NAMES.
    place_slot: which drop spot (:func:`place_spots`, cyclic) the object goes to, e.g. the
        number of objects placed so far in the run.
    Raises UnreachableGraspError (no consistent branch; reason "arm": on both branches an arm
    link would come within ``cfg.arm_wall_margin`` of a bin wall on a move near the bins,
    :mod:`rgbsq.cell.arm_clearance`) or InvalidInputError (bad input).
    """
    cfg = cfg or PickConfig()
    T = _check_pose(T_world_grasp, "T_world_grasp")
    q0 = np.asarray(q_current, dtype=float)
    if q0.shape != (6,) or not np.all(np.isfinite(q0)):
        raise InvalidInputError(f"q_current must be 6 finite angles [rad], got {q_current!r}")
    if not (np.isfinite(width) and 0.0 <= width <= grp.GAP_MAX_M + 1e-9):
        raise InvalidInputError(f"width must be in [0, {grp.GAP_MAX_M}] m, got {width}")
    spots = place_spots(cell, cfg)
    spot = spots[int(place_slot) % len(spots)]
    options, errors = [], []
    for flipped, Tg in ((False, T), (True, T @ _FLIP_Z)):
        try:
            poses, joints = solve_branch(Tg, q0, cell, cfg, spot)
        except UnreachableGraspError as error:
            errors.append(error)
            continue
        order = [q0] + [joints[n] for n in POSE_NAMES]
        cost = sum(float(np.max(np.abs(b - a))) for a, b in itertools.pairwise(order))
        options.append((cost, flipped, poses, joints))
    if not options:
        raise UnreachableGraspError(errors[0].reason, "; ".join(str(e) for e in errors))
    walls = bin_walls(cell)
    blocked = []
    for _cost, flipped, poses, joints in sorted(options, key=lambda o: o[0]):
        steps = _pick_steps(poses, joints, q0, cell, cfg, width)
        contact = arm_wall_contact(steps, cell, cfg, walls)
        if contact is None:
            return PickPlan(poses, joints, flipped, steps)
        blocked.append(contact)
    raise UnreachableGraspError(
        "arm",
        "; ".join(
            f"the {link} would come within {cfg.arm_wall_margin * 1e3:.0f} mm of the "
            f"{wall} on the {step} move"
            for step, link, wall in blocked
        ),
    )


#: the straight moves of a pick that run near the bins (checked by :func:`arm_wall_contact`)
_NEAR_BIN_STEPS = ("down", "descend", "lift", "lower", "retreat")


def arm_wall_contact(
    steps: tuple[Step, ...], cell: CellConfig, cfg: PickConfig, walls: list[WallBox]
) -> tuple[str, str, str] | None:
    """(step, link, wall) of the first arm link that comes within ``cfg.arm_wall_margin`` of a
    bin wall on a move near the bins (:mod:`rgbsq.cell.arm_clearance`), or None."""
    for step in steps:
        if step.trajectory is None or step.name not in _NEAR_BIN_STEPS:
            continue
        contact = first_arm_contact(
            waypoints(step.trajectory.positions),
            cell.T_world_base,
            walls,
            margin=cfg.arm_wall_margin,
        )
        if contact is not None:
            return step.name, contact.link, contact.wall
    return None


def _pick_steps(
    poses: dict[str, np.ndarray],
    joints: dict[str, np.ndarray],
    q0: np.ndarray,
    cell: CellConfig,
    cfg: PickConfig,
    width: float,
) -> tuple[Step, ...]:
    """The steps of one pick along the poses and joints of :func:`solve_branch`."""
    free = JointLimits().scaled(cfg.velocity_scale, cfg.acceleration_scale)
    slow = _slow_limits(cfg)
    opening = min(grp.GAP_MAX_M, float(width) + cfg.open_margin)

    def move(name: str, qa: np.ndarray, qb: np.ndarray, limits: JointLimits) -> Step:
        return Step(name, "arm", plan_point_to_point(qa, qb, limits, dt=cfg.trajectory_dt))

    T_base_world = invert_transform(np.asarray(cell.T_world_base, dtype=float))

    def line(name: str, a: str, b: str, limits: JointLimits) -> Step:
        Ta, Tb = T_base_world @ poses[a], T_base_world @ poses[b]
        traj = straight_line(Ta, Tb, joints[a], joints[b], limits, cfg.trajectory_dt)
        return Step(name, "arm", traj)

    j = joints
    steps = [
        Step("open", "gripper", knuckle=float(grp.knuckle_from_gap(opening))),
        move("approach", q0, j["above"], free),
    ]
    if np.linalg.norm(poses["above"][:3, 3] - poses["pregrasp"][:3, 3]) > 1e-3:
        steps.append(line("down", "above", "pregrasp", free))
    steps += [
        line("descend", "pregrasp", "grasp", slow),
        Step("close", "gripper", knuckle=float(grp.KNUCKLE_MAX_RAD)),
        line("lift", "grasp", "lift", slow),
        move("transfer", j["lift"], j["transfer"], free),
        line("lower", "transfer", "place", slow),
        Step("release", "gripper", knuckle=0.0),
        line("retreat", "place", "transfer", free),
    ]
    return tuple(steps)


def straight_line(
    T_base_a: np.ndarray,
    T_base_b: np.ndarray,
    qa: np.ndarray,
    qb: np.ndarray,
    limits: JointLimits,
    dt: float,
) -> JointTrajectory:
    """A move whose TCP follows the straight segment a -> b (same orientation at both ends).

    The timing comes from ruckig's joint move qa -> qb (rest to rest, jerk-limited): its progress
    s(t) in [0, 1] (of the joint that moves most) is mapped to the point a + s (b - a), solved by
    IK nearest to the previous sample; velocities are finite differences. Falls back to the
    joint move when an IK sample jumps (near a singularity) or exceeds the speed limit.
    """
    joint = plan_point_to_point(qa, qb, limits, dt=dt)
    delta = qb - qa
    k = int(np.argmax(np.abs(delta)))
    if abs(delta[k]) < 1e-9 or np.abs(T_base_a[:3, :3] - T_base_b[:3, :3]).max() > 1e-6:
        return joint
    s = np.clip((joint.positions[:, k] - qa[k]) / delta[k], 0.0, 1.0)
    q = np.empty_like(joint.positions)
    q_prev = qa
    for i, si in enumerate(s):
        T = T_base_a.copy()
        T[:3, 3] = (1.0 - si) * T_base_a[:3, 3] + si * T_base_b[:3, 3]
        qi = _near(T, q_prev)
        if qi is None or np.max(np.abs(qi - q_prev)) > 0.2:
            return joint
        q[i] = q_prev = qi
    q[0], q[-1] = qa, qb
    if len(q) < 3:
        return joint
    v = np.gradient(q, joint.times, axis=0)
    v[0] = v[-1] = 0.0
    if np.any(np.abs(v) > np.minimum(limits.velocity * 1.2, VELOCITY_MAX)):
        return joint
    a = np.gradient(v, joint.times, axis=0)
    return JointTrajectory(joint.times, q, v, a)


def plan_retreat_up(
    q_current: np.ndarray, cell: CellConfig, cfg: PickConfig
) -> JointTrajectory | None:
    """A slow straight TCP line from where the arm is up to ``cfg.safe_height`` (world z),
    orientation kept; None when the TCP is already that high or the line has no IK.

    The way out of the bin after a step failed low inside it (a descent blocked by an object):
    a free joint move home from there sweeps the wrist through the bin's contents and walls.
    q_current: (6,) joints [rad].
    """
    q0 = np.asarray(q_current, dtype=float)
    if q0.shape != (6,) or not np.all(np.isfinite(q0)):
        raise InvalidInputError(f"q_current must be 6 finite angles [rad], got {q_current!r}")
    T_world_base = np.asarray(cell.T_world_base, dtype=float)
    T_base_now = fk_tcp(q0)
    T_world_now = T_world_base @ T_base_now
    if T_world_now[2, 3] >= cfg.safe_height - 1e-3:
        return None
    T_world_up = _raised(T_world_now, cfg.safe_height)
    T_base_up = invert_transform(T_world_base) @ T_world_up
    q_up = _near(T_base_up, q0)
    if q_up is None:
        return None
    return straight_line(T_base_now, T_base_up, q0, q_up, _slow_limits(cfg), cfg.trajectory_dt)


def plan_move(q_start: np.ndarray, q_goal: np.ndarray, cfg: PickConfig) -> JointTrajectory:
    """A free joint move (e.g. home) with the configured speed scaling."""
    limits = JointLimits().scaled(cfg.velocity_scale, cfg.acceleration_scale)
    return plan_point_to_point(q_start, q_goal, limits, dt=cfg.trajectory_dt)
