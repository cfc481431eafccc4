"""Pick sequence geometry, one consistent IK branch, straight Cartesian segments."""

import itertools

import numpy as np
import pytest

from rgbsq.cell import (
    PickConfig,
    UnreachableGraspError,
    place_spots,
    plan_move,
    plan_pick,
    plan_retreat_up,
)
from rgbsq.cell.sequence import elbow_up
from rgbsq.errors import ConfigError, InvalidInputError
from rgbsq.robot import Q_HOME, fk_tcp
from rgbsq.robot import gripper as grp
from rgbsq.sim.config import BinConfig, CellConfig

CELL = CellConfig()


def _top_down(x, y, z, yaw=0.0):
    c, s = np.cos(yaw), np.sin(yaw)
    T = np.eye(4)
    T[:3, :3] = np.array([[c, s, 0.0], [s, -c, 0.0], [0.0, 0.0, -1.0]])
    T[:3, 3] = [x, y, z]
    return T


def _tilted(x, y, z, tilt):
    """Approach tilted by ``tilt`` rad from straight down about world x."""
    T = _top_down(x, y, z)
    c, s = np.cos(tilt), np.sin(tilt)
    T[:3, :3] = np.array([[1, 0, 0], [0, c, -s], [0, s, c]]) @ T[:3, :3]
    return T


def _arm_steps(plan):
    return {s.name: s for s in plan.steps if s.kind == "arm"}


@pytest.mark.parametrize(
    "T",
    [
        _top_down(0.40, -0.28, 0.05),
        _top_down(0.30, -0.20, 0.04, yaw=0.7),
        _top_down(0.52, -0.38, 0.06, yaw=-1.2),
        _tilted(0.42, -0.30, 0.06, 0.5),
    ],
)
def test_sequence_poses_and_fk(T):
    cfg = PickConfig()
    plan = plan_pick(T, 0.04, Q_HOME, CELL, cfg)
    poses, q = plan.T_world_tcp, plan.joints
    grasp = poses["grasp"]
    # the grasp is the requested one, possibly turned by pi about the approach
    assert np.allclose(grasp[:3, 3], T[:3, 3])
    assert np.allclose(grasp[:3, 2], T[:3, 2])
    assert np.allclose(grasp[:3, 0], -T[:3, 0] if plan.flipped else T[:3, 0])
    # pre-grasp: standoff back along the approach; above it: straight up at the safe height;
    # lift: straight up to the safe height (at least cfg.lift)
    pre = T[:3, 3] - cfg.standoff * T[:3, 2]
    assert np.allclose(poses["pregrasp"][:3, 3], pre)
    assert np.allclose(poses["above"][:3, 3], [pre[0], pre[1], max(pre[2], cfg.safe_height)])
    lift_z = max(T[2, 3] + cfg.lift, cfg.safe_height)
    assert np.allclose(poses["lift"][:3, 3], [T[0, 3], T[1, 3], lift_z])
    for name in ("above", "pregrasp", "lift"):
        assert np.allclose(poses[name][:3, :3], T[:3, :3] if not plan.flipped else grasp[:3, :3])
    floor = CELL.target_bin.T_world_bin[:3, 3]  # slot 0: the bin centre
    assert np.allclose(poses["transfer"][:3, 3], floor + np.array([0.0, 0.0, cfg.transfer_height]))
    assert np.allclose(poses["place"][:3, 3], floor + np.array([0.0, 0.0, cfg.place_height]))
    # every joint solution reaches its pose (FK round trip through the robot base)
    for name, T_pose in poses.items():
        assert np.allclose(fk_tcp(q[name]), T_pose, atol=1e-6), name
    # one branch: no big joint change between pre-grasp, grasp and lift, nor transfer/place
    for a, b in (
        ("above", "pregrasp"),
        ("above", "grasp"),
        ("above", "lift"),
        ("transfer", "place"),
    ):
        assert np.max(np.abs(q[a] - q[b])) <= cfg.branch_tol_rad
    # the free moves start and end elbow-up (upper arm high above the bin walls)
    assert elbow_up(q["above"]) and elbow_up(q["transfer"])


def test_steps_order_chain_and_gripper():
    T = _top_down(0.40, -0.28, 0.05)
    plan = plan_pick(T, 0.05, Q_HOME, CELL)
    names = [s.name for s in plan.steps]
    assert names == [
        "open",
        "approach",
        "down",
        "descend",
        "close",
        "lift",
        "transfer",
        "lower",
        "release",
        "retreat",
    ]
    # consecutive arm steps chain: each starts where the previous ended, starting at q_current
    q = Q_HOME
    for step in plan.steps:
        if step.kind == "arm":
            assert np.allclose(step.trajectory.positions[0], q, atol=1e-9)
            assert np.allclose(step.trajectory.velocities[-1], 0.0)
            q = step.trajectory.positions[-1]
    assert np.allclose(q, plan.joints["transfer"])
    assert plan.steps[0].knuckle == pytest.approx(float(grp.knuckle_from_gap(0.05)))
    assert plan.steps[4].knuckle == pytest.approx(grp.KNUCKLE_MAX_RAD)
    assert plan.steps[8].knuckle == 0.0
    assert plan.motion_s == pytest.approx(sum(s.duration for s in plan.steps))
    assert plan.motion_s > 0


@pytest.mark.parametrize(
    "segment",
    [("down", "above", "pregrasp"), ("descend", "pregrasp", "grasp"), ("lift", "grasp", "lift")],
)
def test_cartesian_segments_are_straight(segment):
    name, a, b = segment
    plan = plan_pick(_tilted(0.42, -0.30, 0.06, 0.4), 0.04, Q_HOME, CELL)
    traj = _arm_steps(plan)[name].trajectory
    pts = fk_tcp(traj.positions)[:, :3, 3]
    pa, pb = plan.T_world_tcp[a][:3, 3], plan.T_world_tcp[b][:3, 3]
    u = (pb - pa) / np.linalg.norm(pb - pa)
    rel = pts - pa
    off_line = np.linalg.norm(rel - np.outer(rel @ u, u), axis=1)
    assert off_line.max() < 1e-4  # [m]
    progress = rel @ u
    assert np.all(np.diff(progress) > -1e-6)  # monotone along the segment
    # joint speeds stay within the UR5e limit
    assert np.abs(traj.velocities).max() <= np.pi


def test_slower_scaling_takes_longer():
    T = _top_down(0.40, -0.28, 0.05)
    fast = plan_pick(T, 0.04, Q_HOME, CELL, PickConfig(velocity_scale=1.0, acceleration_scale=1.0))
    slow = plan_pick(T, 0.04, Q_HOME, CELL, PickConfig(velocity_scale=0.2, acceleration_scale=0.2))
    assert slow.motion_s > 1.5 * fast.motion_s


def test_unreachable_grasp_raises():
    with pytest.raises(UnreachableGraspError) as info:
        plan_pick(_top_down(1.6, -0.28, 0.05), 0.04, Q_HOME, CELL)
    assert info.value.reason == "pregrasp"


def test_branch_tolerance_rejects():
    # a tiny branch tolerance cannot be met by a 25 cm descent
    with pytest.raises(UnreachableGraspError):
        plan_pick(
            _top_down(0.40, -0.28, 0.05), 0.04, Q_HOME, CELL, PickConfig(branch_tol_rad=0.01)
        )


def test_bad_inputs():
    T = _top_down(0.40, -0.28, 0.05)
    with pytest.raises(InvalidInputError):
        plan_pick(T, 0.2, Q_HOME, CELL)
    with pytest.raises(InvalidInputError):
        plan_pick(T[:3], 0.04, Q_HOME, CELL)
    with pytest.raises(InvalidInputError):
        plan_pick(T, 0.04, np.full(6, np.nan), CELL)
    with pytest.raises(ConfigError):
        PickConfig(place_height=0.5, transfer_height=0.3)
    with pytest.raises(ConfigError):
        PickConfig(velocity_scale=0.0)


def test_drop_spots_cover_the_target_bin_apart_and_each_once_per_cycle():
    cfg = PickConfig()  # 3 x 3 over half the bin
    spots = place_spots(CELL, cfg)
    b = CELL.target_bin
    local = (np.column_stack([spots, np.ones(len(spots))]) @ np.linalg.inv(b.T_world_bin).T)[:, :3]
    lx, ly, _ = b.inner_size
    assert len(spots) == 9 and len(np.unique(local.round(6), axis=0)) == 9
    assert np.allclose(local[:, 2], 0.0)  # on the inner floor
    assert np.allclose(np.ptp(local[:, 0]), 0.5 * lx) and np.allclose(
        np.ptp(local[:, 1]), 0.5 * ly
    )
    assert np.allclose(local[0, :2], 0.0)  # the first object goes to the centre
    # each next spot is the farthest from those used before: the second is a corner, and no two
    # consecutive objects land on neighbouring spots
    assert np.allclose(np.abs(local[1, :2]), [0.25 * lx, 0.25 * ly])
    steps = np.linalg.norm(np.diff(local[:, :2], axis=0), axis=1)
    assert steps.min() > 0.25 * ly - 1e-9, steps
    assert np.allclose(
        place_spots(CELL, PickConfig(place_columns=1, place_rows=1)), b.T_world_bin[:3, 3]
    )
    with pytest.raises(ConfigError):
        PickConfig(place_columns=0)
    with pytest.raises(ConfigError):
        PickConfig(place_spread=1.0)


def test_each_pick_of_a_run_places_above_its_own_spot():
    cfg = PickConfig()
    spots = place_spots(CELL, cfg)
    T = _top_down(0.40, -0.28, 0.05, yaw=0.4)
    centre = CELL.target_bin.T_world_bin[:3, 3]
    up = np.array([0.0, 0.0, cfg.place_height])
    at_spot = 0
    for slot in range(len(spots) + 2):
        plan = plan_pick(T, 0.04, Q_HOME, CELL, cfg, place_slot=slot)
        spot = spots[slot % len(spots)]
        place = plan.T_world_tcp["place"][:3, 3]
        # above its spot, or above the centre where the transfer to the spot would swing
        # (test_no_transfer_to_a_drop_spot_swings_a_joint_by_more_than_the_limit)
        assert np.allclose(place, spot + up) or np.allclose(place, centre + up), (slot, place)
        at_spot += np.allclose(place, spot + up)
        assert np.allclose(fk_tcp(plan.joints["place"]), plan.T_world_tcp["place"], atol=1e-6)
    assert at_spot >= len(spots), at_spot


def test_a_drop_spot_out_of_reach_falls_back_to_the_bin_centre():
    # a target bin at the edge of the arm's reach: its far spots have no IK, its centre has
    cell = CellConfig(target_bin=BinConfig(centre=(0.55, 0.55)))
    cfg = PickConfig(place_spread=0.9)
    spots = place_spots(cell, cfg)
    centre = cell.target_bin.T_world_bin[:3, 3]
    T = _top_down(0.40, -0.28, 0.05, yaw=0.4)
    up = np.array([0.0, 0.0, cfg.place_height])
    at_spot = at_centre = 0
    for slot, spot in enumerate(spots):
        plan = plan_pick(T, 0.04, Q_HOME, cell, cfg, place_slot=slot)
        place = plan.T_world_tcp["place"][:3, 3]
        far = np.linalg.norm(spot[:2]) > np.linalg.norm(centre[:2]) + 0.05
        if np.allclose(place, spot + up):
            at_spot += 1
        else:
            assert far, (slot, spot)  # only spots farther out than the centre fall back
            assert np.allclose(place, centre + up), (slot, place)
            at_centre += 1
        assert np.allclose(fk_tcp(plan.joints["place"]), plan.T_world_tcp["place"], atol=1e-6)
    assert at_spot >= 3 and at_centre >= 3, (at_spot, at_centre)


def test_no_transfer_to_a_drop_spot_swings_a_joint_by_more_than_the_limit():
    """Towards the target bin's far corner the elbow-up solution nearest the lift turned the
    elbow and wrist by ~2.7 rad for some grasps, a swing that threw cups out of the cell; such a
    spot's object goes to the bin centre instead, other spots keep theirs."""
    cfg = PickConfig()
    spots = place_spots(CELL, cfg)
    kept = 0
    for x, y, yaw in itertools.product((0.28, 0.40, 0.52), (-0.36, -0.28, -0.20), (0.0, 0.8, 2.0)):
        T = _top_down(x, y, 0.05, yaw=yaw)
        for slot, spot in enumerate(spots):
            plan = plan_pick(T, 0.04, Q_HOME, CELL, cfg, place_slot=slot)
            transfer = next(s for s in plan.steps if s.name == "transfer").trajectory.positions
            swing = np.abs(transfer[-1] - transfer[0]).max()
            assert swing <= 2.0, (x, y, yaw, slot, swing)  # rad
            kept += np.allclose(plan.T_world_tcp["place"][:2, 3], spot[:2])
    print(f"kept at their spot: {kept} of {27 * len(spots)}")
    assert kept >= 0.8 * 27 * len(spots), kept


def test_the_transfer_turns_the_tool_with_the_base_and_never_swings_it_up_and_out():
    """A run leaves the wrist wherever its last picks took it: here (from a pick-physics run,
    seed 207) wrist 3 at 5.38 rad. Carrying the grasp's world yaw to the target bin would turn
    it past its 2 pi limit, and the elbow-up solution nearest the lift then swung the elbow and
    wrist 1 by 2.6-2.9 rad and the TCP up to z = 1.26 m, which threw a 24 g box out of the
    cell. Turned with the base, the wrists keep their angles and the TCP stays at the transfer
    height."""
    cfg = PickConfig()
    q_lift = np.array([-0.85, -1.29, 1.35, 4.49, -1.36, 5.38])
    T = fk_tcp(q_lift)
    T[2, 3] = 0.146
    top = CELL.target_bin.T_world_bin[2, 3] + cfg.transfer_height
    for slot in range(len(place_spots(CELL, cfg))):
        plan = plan_pick(T, 0.05, q_lift, CELL, cfg, place_slot=slot)
        transfer = next(s for s in plan.steps if s.name == "transfer").trajectory.positions
        dq = np.abs(transfer[-1] - transfer[0])
        assert dq[3:].max() < 0.5, (slot, dq)  # rad: the wrists barely turn
        assert dq[0] == dq.max(), (slot, dq)  # the shoulder pan does the transfer
        tcp_z = np.array([fk_tcp(q)[2, 3] for q in transfer])
        assert tcp_z.max() < top + 0.05, (slot, tcp_z.max())  # m


def test_plan_move_home():
    q = np.array([0.3, -1.2, 1.0, -1.4, -1.57, 0.2])
    traj = plan_move(q, Q_HOME, PickConfig())
    assert np.allclose(traj.positions[0], q) and np.allclose(traj.positions[-1], Q_HOME)


def test_retreat_up_leaves_the_bin_on_a_vertical_line():
    cfg = PickConfig()
    plan = plan_pick(_tilted(0.42, -0.30, 0.06, 0.4), 0.04, Q_HOME, CELL, cfg)
    q_low = plan.joints["grasp"]  # stopped where a descent ends, low inside the bin
    traj = plan_retreat_up(q_low, CELL, cfg)
    assert traj is not None
    T_world = np.asarray(CELL.T_world_base) @ fk_tcp(traj.positions)
    start = T_world[0]
    assert np.allclose(start[:3, 3], plan.T_world_tcp["grasp"][:3, 3], atol=1e-6)
    # straight up: x, y and orientation stay, z rises monotonically to the safe height
    assert np.abs(T_world[:, :2, 3] - start[:2, 3]).max() < 1e-4
    assert np.abs(T_world[:, :3, :3] - start[:3, :3]).max() < 1e-4
    assert np.all(np.diff(T_world[:, 2, 3]) > -1e-6)
    assert T_world[-1, 2, 3] == pytest.approx(cfg.safe_height, abs=1e-4)
    # already at the safe height: nothing to do
    assert plan_retreat_up(plan.joints["lift"], CELL, cfg) is None
    with pytest.raises(InvalidInputError):
        plan_retreat_up(np.full(6, np.nan), CELL, cfg)
