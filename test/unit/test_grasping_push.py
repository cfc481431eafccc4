"""Wall / neighbour pushes: geometry of the planned push, and a real push in the PyBullet cell."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from rgbsq.errors import ConfigError
from rgbsq.grasping import BinGeometry, SceneObject
from rgbsq.grasping.push import PushConfig, fresh_pushes_first, push_candidates, wall_gaps
from rgbsq.sq import Superquadric

BIN = BinGeometry(np.eye(4), inner_size=(0.40, 0.30, 0.15))


def _lying_can(x: float, y: float, radius: float = 0.033, half_len: float = 0.06):
    """A cylinder SQ lying with its axis along world x, resting on the bin floor (z = 0)."""
    R = np.array([[0.0, 0.0, 1.0], [0.0, 1.0, 0.0], [-1.0, 0.0, 0.0]])  # SQ z -> world x
    return Superquadric(
        scales=np.array([radius, radius, half_len]),
        shapes=np.array([0.1, 1.0]),
        rotation=R,
        translation=np.array([x, y, radius]),
    )


def _objects(*sqs: Superquadric) -> list[SceneObject]:
    out = []
    for i, sq in enumerate(sqs, start=1):
        pts = sq.sample_surface(300, rng=np.random.default_rng(i))
        out.append(SceneObject(i, sq, pts[pts[:, 2] > sq.translation[2]]))
    return out


def test_can_against_a_wall_is_pushed_straight_away_from_it():
    sq = _lying_can(0.0, 0.15 - 0.033 - 0.001)  # 1 mm from the y+ wall
    cfg = PushConfig()
    pushes = push_candidates(_objects(sq), BIN, config=cfg)
    assert len(pushes) == 1
    push = pushes[0]
    assert push.walls == ("bin/wall_y+",)
    assert push.wall_gap == pytest.approx(0.001, abs=0.002)
    np.testing.assert_allclose(push.direction, [0.0, -1.0, 0.0], atol=1e-9)
    # closed fingers coming down (leaning away from the wall at most 35 deg), their tips on
    # the wall side of the top, pressing press_depth into it
    from rgbsq.grasping import GraspPlannerConfig

    T = push.T_world_start
    z = T[:3, 2]
    assert z[2] < -np.cos(np.radians(35.0)) - 1e-9 and z[1] >= -1e-9  # tips lean to the wall
    tip = T[:3, 3] + GraspPlannerConfig().gripper.tip_ahead * z
    assert tip[1] > sq.translation[1]
    top_z = 2 * 0.033
    assert top_z - cfg.press_depth - 0.004 < tip[2] < top_z
    # the drag is horizontal, push.distance long, and moves the can away from the wall
    delta = push.T_world_end[:3, 3] - T[:3, 3]
    np.testing.assert_allclose(delta, push.distance * push.direction, atol=1e-9)
    moved = sq.sample_surface(500) + delta
    assert wall_gaps(moved, BIN)["bin/wall_y+"] > 0.05


def test_free_object_is_only_nudged_towards_the_centre_when_nothing_is_cramped():
    free = _lying_can(0.08, 0.05)
    assert push_candidates(_objects(free), BIN, config=PushConfig(nudge_open=False)) == []
    (nudge,) = push_candidates(_objects(free), BIN)
    assert nudge.walls == ("open",)
    towards_centre = -np.array([0.08, 0.05, 0.0]) / np.hypot(0.08, 0.05)
    np.testing.assert_allclose(nudge.direction, towards_centre, atol=1e-9)
    # a cramped object is pushed instead; the free one is left alone
    cramped = _lying_can(-0.05, -(0.15 - 0.033 - 0.001))
    pushes = push_candidates(_objects(free, cramped), BIN)
    assert [p.instance_id for p in pushes] == [2] and pushes[0].walls == ("bin/wall_y-",)


def test_two_touching_cans_are_pushed_apart():
    a, b = _lying_can(0.0, 0.0331), _lying_can(0.0, -0.0331)
    pushes = {p.instance_id: p for p in push_candidates(_objects(a, b), BIN)}
    assert set(pushes) == {1, 2}
    assert pushes[1].direction[1] > 0.9 and pushes[2].direction[1] < -0.9
    assert pushes[1].walls == ("obj/2",) and pushes[2].walls == ("obj/1",)


def _missed_box(x: float, y: float, half: float = 0.02, height: float = 0.06) -> np.ndarray:
    """Points (N, 3) of the visible top and sides of a box no instance holds (2 mm grid)."""
    g = np.arange(-half, half + 1e-9, 0.002)
    zs = np.arange(0.004, height + 1e-9, 0.002)
    top = np.stack(np.meshgrid(g, g, [height], indexing="ij"), axis=-1).reshape(-1, 3)
    sides = [
        np.stack(np.meshgrid([s * half], g, zs, indexing="ij"), axis=-1).reshape(-1, 3)
        for s in (-1, 1)
    ] + [
        np.stack(np.meshgrid(g, [s * half], zs, indexing="ij"), axis=-1).reshape(-1, 3)
        for s in (-1, 1)
    ]
    return np.concatenate([top, *sides]) + np.array([x, y, 0.0])


def test_unsegmented_content_is_a_neighbour_the_push_keeps_clear_of():
    """A can against the y+ wall is pushed straight away from it; a box the masks missed
    lying 4 cm in that direction stops that drag: the push shortens so that the can stays
    clear of the box. A can in the open beside a missed box is pushed
    away from the box rather than nudged to the centre."""
    can = _lying_can(0.0, 0.15 - 0.033 - 0.001)
    (free,) = push_candidates(_objects(can), BIN)
    np.testing.assert_allclose(free.direction, [0.0, -1.0, 0.0], atol=1e-9)
    assert free.distance == pytest.approx(PushConfig().distance)
    box = _missed_box(0.0, 0.15 - 0.066 - 0.04 - 0.02)  # its near side 4 cm from the can
    (push,) = push_candidates(_objects(can), BIN, unsegmented=box)
    assert push.walls == ("bin/wall_y+",)  # the box is not near: it only limits the drag
    moved = can.sample_surface(500, rng=np.random.default_rng(0)) + push.distance * push.direction
    from scipy.spatial import cKDTree

    assert cKDTree(box).query(moved)[0].min() >= 0.003
    assert push.distance < free.distance
    # NaN rows are dropped: the same push as without the box
    (nan,) = push_candidates(_objects(can), BIN, unsegmented=np.full((3, 3), np.nan))
    np.testing.assert_allclose(nan.T_world_start, free.T_world_start)
    # in the open, 1 cm from a missed box on its y+ side: pushed along -y, not nudged
    open_can = _lying_can(0.05, 0.0)
    beside = _missed_box(0.05, 0.033 + 0.01 + 0.02)
    (away,) = push_candidates(_objects(open_can), BIN, unsegmented=beside)
    assert away.walls == ("unsegmented",) and away.direction[1] < -0.9


def test_the_targets_own_unsegmented_fringe_does_not_turn_or_shorten_its_push():
    """Mask-edge points 10 mm off a can's SQ, on its free side (no SQ owns them: beyond the
    8 mm attach distance), are the can's own: it gets the push it gets without them. With
    ``own_fringe`` 0 they are a neighbour on the free side and the push turns and shortens."""
    can = _lying_can(0.0, 0.15 - 0.033 - 0.001)
    (free,) = push_candidates(_objects(can), BIN)
    grown = Superquadric(
        np.asarray(can.scales) + np.array([0.0, 0.010, 0.010]),
        can.shapes,
        can.rotation,
        can.translation,
    )
    pts = grown.sample_surface(800, rng=np.random.default_rng(1))
    fringe = pts[(pts[:, 2] > can.translation[2]) & (pts[:, 1] < can.translation[1])]
    (own,) = push_candidates(_objects(can), BIN, unsegmented=fringe)
    np.testing.assert_allclose(own.direction, free.direction, atol=1e-9)
    assert own.distance == free.distance
    (other,) = push_candidates(
        _objects(can), BIN, config=PushConfig(own_fringe=0.0), unsegmented=fringe
    )
    # the figures PushConfig.own_fringe quotes: 3/10 of the drag, turned about 50°
    assert other.distance == pytest.approx(0.3 * free.distance)
    turn = np.degrees(np.arccos(np.clip(other.direction @ free.direction, -1.0, 1.0)))
    assert 45.0 < turn < 55.0
    with pytest.raises(ConfigError, match="own_fringe"):
        PushConfig(own_fringe=-0.01)


def test_can_wedged_between_opposite_walls_gets_no_push():
    narrow = BinGeometry(np.eye(4), inner_size=(0.40, 0.067, 0.15))
    assert push_candidates(_objects(_lying_can(0.0, 0.0)), narrow) == []


def test_a_push_that_was_already_done_goes_after_the_other_objects_pushes():
    # two cans against opposite walls: two pushes, most cramped first
    first, second = _lying_can(0.0, 0.15 - 0.034), _lying_can(0.0, -0.15 + 0.040)
    pushes = push_candidates(_objects(first, second), BIN)
    assert [p.instance_id for p in pushes] == [1, 2]
    assert fresh_pushes_first(pushes, []) == pushes
    # can 1 was pushed from (nearly) the same place in the same direction: it did not move
    # out, so can 2's push goes first; can 1's is still there as the last resort
    moved = pushes[0].T_world_start.copy()
    moved[:3, 3] += [0.01, -0.005, 0.0]
    done = dataclasses.replace(pushes[0], T_world_start=moved)
    assert [p.instance_id for p in fresh_pushes_first(pushes, [done])] == [2, 1]
    # the same object pushed elsewhere or the other way is not a repeat
    far = moved.copy()
    far[:3, 3] += [0.05, 0.0, 0.0]
    other_way = dataclasses.replace(done, direction=-done.direction)
    for earlier in ([dataclasses.replace(done, T_world_start=far)], [other_way]):
        assert [p.instance_id for p in fresh_pushes_first(pushes, earlier)] == [1, 2]


def test_push_config_rejects_out_of_range_values():

    with pytest.raises(ConfigError, match="distance"):
        PushConfig(distance=0.0)
    with pytest.raises(ConfigError, match="contact_fractions"):
        PushConfig(contact_fractions=(1.5,))
    with pytest.raises(ConfigError, match="tilts_deg"):
        PushConfig(tilts_deg=(90.0,))


@pytest.mark.slow
def test_push_moves_a_can_off_the_wall_in_the_cell_by_contact_only():
    pytest.importorskip("pybullet")
    from rgbsq.bridge import SimSession, SimSessionConfig
    from rgbsq.cell import PickConfig
    from rgbsq.cell.oracle import source_bin_geometry, visible_cloud
    from rgbsq.cell.push_motion import plan_push_motion
    from rgbsq.evaluation.inprocess import execute_plan
    from rgbsq.sim.builtin_objects import builtin_specs

    spec = next(s for s in builtin_specs() if s.name == "builtin/can_tall")
    with SimSession(SimSessionConfig()) as session:
        session.reset_scene(0, "builtin", 1)
        cell_cfg = session.config.cell
        bin_geometry = source_bin_geometry(cell_cfg)
        T_bin = bin_geometry.T_world_bin
        with session._lock:
            for inst in list(session.cell.instances()):
                session.cell.remove_object(inst.id)
            T = np.eye(4)
            T[:3, :3] = [[0.0, 0.0, 1.0], [0.0, 1.0, 0.0], [-1.0, 0.0, 0.0]]
            T[:3, 3] = T_bin[:3, 3] + [0.0, 0.15 - 0.034, 0.034]
            can = session.cell.add_object(spec, T)
            session.cell.step(240)
            sq = session.cell.gt_superquadrics_world()[can]
        gap_before = wall_gaps(sq.sample_surface(500), bin_geometry)["bin/wall_y+"]
        assert gap_before < 0.01
        camera = np.asarray(cell_cfg.camera.position, dtype=float)
        pushes = push_candidates([SceneObject(can, sq, visible_cloud(sq, camera))], bin_geometry)
        assert pushes, "no push planned for a can lying against the wall"
        plan = plan_push_motion(pushes[0], session.arm_positions(), cell_cfg, PickConfig())
        outcome, step, reason, _ = execute_plan(session, plan, PickConfig())
        assert outcome == "success", (step, reason)
        with session._lock:
            session.cell.step(120)
            sq_after = session.cell.gt_superquadrics_world()[can]
            constraints = session.cell.p.getNumConstraints(physicsClientId=session.cell.client)
        assert constraints == 1  # only the finger coupling: nothing glued the can to the gripper
    gap_after = wall_gaps(sq_after.sample_surface(500), bin_geometry)["bin/wall_y+"]
    assert gap_after > gap_before + 0.02, (gap_before, gap_after)


def test_a_push_is_planned_from_the_arm_left_over_the_target_bin_with_its_wrist_turned():
    """After a place the wrist can be turned over (wrist 2 at +pi/2): from there the elbow-up
    branch nearest the arm reached the drag's end only on another branch, and the push of a
    cup against the x+ wall (two ideal runs) was refused round after round. The plan now also
    seeks the branch near home and the push turned by pi about its approach: it is planned,
    every pose on one branch, the TCP where the push asks, and it starts from the arm."""
    from rgbsq.cell import PickConfig
    from rgbsq.cell.push_motion import PUSH_POSE_NAMES, _push_joints, plan_push_motion
    from rgbsq.cell.sequence import UnreachableGraspError, _raised
    from rgbsq.geometry.transforms import invert_transform
    from rgbsq.grasping.push import PushCandidate, _pose
    from rgbsq.robot.gripper import T_TOOL0_TCP
    from rgbsq.robot.kinematics import fk_tool0
    from rgbsq.sim.config import CellConfig

    cell, cfg = CellConfig(), PickConfig()
    d = np.array([-1.0, 0.0, 0.0])
    start = _pose(np.zeros(3), np.array([0.0, -1.0, 0.0]), d, 0.0, 0.0)
    start[:3, 3] = [0.577, -0.2146, 0.0936]  # the TCP of the pushes the runs refused
    end = start.copy()
    end[:3, 3] += 0.07 * d
    push = PushCandidate(1, start, end, d, 0.07, 0.0016, ("bin/wall_x+",))
    q_after_place = np.array([0.334, -1.128, 1.288, 1.41, 1.571, 0.684])
    T_base_world = invert_transform(np.asarray(cell.T_world_base, dtype=float))
    pre = start.copy()
    pre[:3, 3] -= cfg.standoff * start[:3, 2]
    as_before = {
        "above": _raised(pre, cfg.safe_height),
        "pregrasp": pre,
        "contact": start,
        "end": end,
        "raise": _raised(end, cfg.safe_height),
    }
    with pytest.raises(UnreachableGraspError, match="different IK branch"):
        _push_joints(as_before, q_after_place, T_base_world, cfg)  # the branch near the arm
    plan = plan_push_motion(push, q_after_place, cell, cfg)
    q_above = plan.joints["above"]
    for name in PUSH_POSE_NAMES:
        assert np.max(np.abs(plan.joints[name] - q_above)) <= cfg.branch_tol_rad, name
        T = cell.T_world_base @ fk_tool0(plan.joints[name]) @ T_TOOL0_TCP
        np.testing.assert_allclose(T, plan.T_world_tcp[name], atol=1e-6)
    for name, target in (("contact", start), ("end", end)):
        np.testing.assert_allclose(plan.T_world_tcp[name][:3, 3], target[:3, 3], atol=1e-9)
        np.testing.assert_allclose(plan.T_world_tcp[name][:3, 2], target[:3, 2], atol=1e-9)
    approach = next(s for s in plan.steps if s.name == "approach").trajectory
    np.testing.assert_allclose(approach.positions[0], q_after_place, atol=1e-9)


def test_push_eval_summary_counts_backward_and_turned_pushes():
    from rgbsq.evaluation.push_eval import summarise

    rows = [
        {"along_m": 0.035, "distance_m": 0.035, "turn_deg": 2.0, "sink_m": -0.002},
        {"along_m": -0.007, "distance_m": 0.07, "turn_deg": 90.0, "sink_m": -0.004},
        {"along_m": 0.014, "distance_m": 0.07, "turn_deg": 10.0, "sink_m": -0.002},
    ]
    s = summarise(rows)
    assert s["n"] == 3
    assert s["median_progress"] == pytest.approx(0.2)
    assert s["fraction_backwards"] == pytest.approx(1 / 3)
    assert s["worst_backwards_m"] == pytest.approx(-0.007)
    assert s["fraction_turned_over"] == pytest.approx(1 / 3)
    assert s["median_sink_m"] == pytest.approx(-0.002)
    assert summarise([]) == {"n": 0}


@pytest.mark.slow
def test_eval_push_measures_a_push_that_moves_its_target_forwards():
    pytest.importorskip("pybullet")
    from rgbsq.evaluation.push_eval import PushEvalOptions, run_push_eval

    with pytest.raises(ConfigError, match="scenes"):
        PushEvalOptions(scenes=0)
    out = run_push_eval(PushEvalOptions(scenes=1, pushes_per_scene=3))
    assert out["options"]["press_depth"] == PushConfig().press_depth
    # seed 0's three most cramped objects, pushed off their neighbours on the true SQs: most
    # go more than half the drag (one push alone is a single physics outcome, and it differs
    # between machines: the most cramped object went 15 % of it on one, more than half on
    # another)
    assert out["summary"]["n"] == 3
    assert out["summary"]["median_progress"] > 0.5, out["pushes"]
    assert all(row["sink_m"] < 0.0 for row in out["pushes"])  # the fingertips rested on them
