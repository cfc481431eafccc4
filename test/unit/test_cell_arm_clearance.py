"""The arm links stay off the bin walls on the straight moves of a pick near the bins."""

import numpy as np
import pytest

import rgbsq.cell.sequence as sequence
from rgbsq.cell import PickConfig, UnreachableGraspError, plan_pick
from rgbsq.cell.arm_clearance import WallBox, bin_walls, first_arm_contact, waypoints
from rgbsq.errors import ConfigError, InvalidInputError
from rgbsq.robot import Q_HOME
from rgbsq.robot.surface import link_surface_points
from rgbsq.sim.config import CellConfig

CELL = CellConfig()


def _leaning(x, y, z, tilt_deg, azimuth_deg):
    """TCP pose at (x, y, z) whose approach leans ``tilt_deg`` from straight down towards the
    world azimuth ``azimuth_deg``."""
    t, a = np.radians(tilt_deg), np.radians(azimuth_deg)
    approach = np.array([np.sin(t) * np.cos(a), np.sin(t) * np.sin(a), -np.cos(t)])
    closing = np.cross([0.0, 0.0, 1.0], approach)
    closing /= np.linalg.norm(closing)
    T = np.eye(4)
    T[:3, 0], T[:3, 1], T[:3, 2] = closing, np.cross(approach, closing), approach
    T[:3, 3] = (x, y, z)
    return T


#: leans 60 deg towards +x+y near the source bin's y+ wall: wrist 1 meets a wall of the source
#: bin on the way down (in PyBullet too, see the last test)
WRIST_ON_THE_WALL = _leaning(0.40, -0.16, 0.03, 60.0, 45.0)


def test_both_bins_have_four_walls_around_their_inner_volume():
    walls = bin_walls(CELL)
    assert len(walls) == 8 and len({w.name for w in walls}) == 8
    for prefix, b in (("source_bin", CELL.source_bin), ("target_bin", CELL.target_bin)):
        centre = np.asarray(b.T_world_bin)[:3, 3]
        mine = [w for w in walls if w.name.startswith(prefix + "/")]
        assert len(mine) == 4
        for w in mine:  # each wall stands just outside the inner volume, on the bin's floor
            offset = w.T_world_box[:3, 3] - centre
            k = int(np.argmax(np.abs(offset[:2])))
            assert abs(offset[k]) == pytest.approx(b.inner_size[k] / 2 + b.wall / 2)
            assert offset[2] == pytest.approx(b.inner_size[2] / 2)


def test_home_is_clear_and_a_wall_through_a_link_is_found_at_its_waypoint():
    walls = bin_walls(CELL)
    assert first_arm_contact(np.stack([Q_HOME] * 3), CELL.T_world_base, walls) is None
    centre = link_surface_points(Q_HOME, ("wrist_2_link",)).mean(axis=0)
    T = np.eye(4)
    T[:3, 3] = centre
    wall = WallBox("test/wall", (0.03, 0.03, 0.03), T)
    away = Q_HOME + np.array([1.0, 0, 0, 0, 0, 0])  # shoulder pan: the wrist swings 0.5 m away
    contact = first_arm_contact(np.stack([away, Q_HOME, away]), np.eye(4), [*walls, wall])
    assert contact is not None
    assert (contact.wall, contact.waypoint) == ("test/wall", 1)
    assert contact.link in ("wrist_1_link", "wrist_2_link", "wrist_3_link")
    only = first_arm_contact(Q_HOME[None], np.eye(4), [wall], links=("wrist_2_link",))
    assert only is not None and only.link == "wrist_2_link"


def test_the_margin_grows_the_walls():
    points = link_surface_points(Q_HOME, ("wrist_3_link",))
    T = np.eye(4)
    T[:3, 3] = (points[:, 0].max() + 0.004 + 0.005, *points[:, 1:].mean(axis=0))
    wall = WallBox("test/wall", (0.01, 0.5, 0.5), T)  # its near face 4 mm from the link
    links = ("wrist_3_link",)
    assert first_arm_contact(Q_HOME[None], np.eye(4), [wall], margin=0.0, links=links) is None
    assert first_arm_contact(Q_HOME[None], np.eye(4), [wall], margin=0.002, links=links) is None
    hit = first_arm_contact(Q_HOME[None], np.eye(4), [wall], margin=0.005, links=links)
    assert hit is not None and hit.link == "wrist_3_link"
    with pytest.raises(InvalidInputError):
        first_arm_contact(Q_HOME[None], np.eye(4), [wall], margin=-0.001)


def test_waypoints_keep_both_ends_and_at_most_n():
    pos = np.arange(60.0).reshape(10, 6)
    assert np.array_equal(waypoints(pos, 20), pos)
    few = waypoints(pos, 4)
    assert len(few) == 4 and np.array_equal(few[0], pos[0]) and np.array_equal(few[-1], pos[-1])


def test_plan_pick_refuses_a_grasp_whose_wrist_meets_a_bin_wall():
    with pytest.raises(UnreachableGraspError) as err:
        plan_pick(WRIST_ON_THE_WALL, 0.05, Q_HOME, CELL, PickConfig())
    assert err.value.reason == "arm"
    assert "wrist_1_link" in str(err.value) and "source_bin/wall_" in str(err.value)
    # the same lean over the middle of the bin keeps the arm clear
    plan_pick(_leaning(0.40, -0.28, 0.05, 30.0, 45.0), 0.05, Q_HOME, CELL, PickConfig())
    with pytest.raises(ConfigError):
        PickConfig(arm_wall_margin=-0.01)


def test_without_the_check_the_simulated_wrist_stops_on_the_wall(monkeypatch):
    from rgbsq.bridge import SimSession, SimSessionConfig
    from rgbsq.evaluation.inprocess import _robot_contacts, _run_arm

    monkeypatch.setattr(sequence, "arm_wall_contact", lambda *args, **kwargs: None)
    with SimSession(SimSessionConfig()) as session:
        plan = plan_pick(WRIST_ON_THE_WALL, 0.05, session.arm_positions(), CELL, PickConfig())
        codes, contacts = [], ()
        for step in plan.steps:
            if step.kind != "arm":
                continue
            code, _message = _run_arm(session, step.trajectory)
            codes.append((step.name, code))
            if code != 0:
                contacts = _robot_contacts(session, 0)
                break
    assert codes[-1][0] in ("down", "descend") and codes[-1][1] != 0, codes
    assert ("wrist_1_link", "source_bin") in contacts, contacts
