"""SimSession without ROS: a trajectory reaches its goal on the physics thread, a blocked or
cancelled one ends with the right code, the gripper closes on an object and reports a stall."""

from __future__ import annotations

import numpy as np
import pytest

from rgbsq.bridge import SimSession, SimSessionConfig, validate_trajectory_goal
from rgbsq.bridge.goals import SUCCESSFUL
from rgbsq.bridge.session import CANCELED
from rgbsq.robot import ur5e
from rgbsq.robot.trajectory import plan_point_to_point


@pytest.fixture(scope="module")
def session():
    with SimSession(SimSessionConfig(real_time_factor=0.0)) as s:
        s.reset_scene(seed=1, object_set="builtin", n_objects=2)
        yield s


def _goal_to(session, q_goal):
    q0 = session.arm_positions()
    plan = plan_point_to_point(q0, q_goal, dt=0.05)
    return validate_trajectory_goal(
        list(ur5e.JOINT_NAMES),
        list(plan.times[1:]),
        plan.positions[1:].tolist(),
        plan.velocities[1:].tolist(),
        q0,
    )


def test_trajectory_reaches_its_goal(session):
    q_goal = session.arm_positions() + np.array([0.4, -0.2, 0.3, 0.1, -0.2, 0.5])
    code, message = session.execute_trajectory(_goal_to(session, q_goal))
    assert code == SUCCESSFUL, message
    assert np.max(np.abs(session.arm_positions() - q_goal)) < 0.01


def test_cancel_stops_the_arm_where_it_is(session):
    start = session.arm_positions()
    q_goal = start + np.array([1.5, 0.0, 0.0, 0.0, 0.0, 0.0])
    t0 = session.sim_time
    code, _ = session.execute_trajectory(
        _goal_to(session, q_goal), is_cancelled=lambda: session.sim_time - t0 > 0.3
    )
    assert code == CANCELED
    reached = session.arm_positions()
    assert 0.02 < abs(reached[0] - start[0]) < 1.4  # moved, but stopped well short


def test_feedback_reports_desired_and_actual(session):
    seen = []
    q_goal = session.arm_positions() + 0.2
    code, _ = session.execute_trajectory(
        _goal_to(session, q_goal),
        on_feedback=lambda d, a: seen.append((d.copy(), a.copy())),
        feedback_period_s=0.0,
    )
    assert code == SUCCESSFUL
    assert seen and all(np.max(np.abs(d - a)) < 0.2 for d, a in seen)


def test_free_running_motion_is_not_paid_back_after_a_gripper_command(session):
    """real_time_factor 0: a move right after a (free-running) gripper command must not wait
    for the wall clock to catch up with the sim time the gripper gained (a bug made every
    such move slower than real time)."""
    import time

    home = session.arm_positions()
    sim = wall = 0.0
    for k in range(4):
        time.sleep(0.05)  # idle, as while a controller plans the next move
        goal = _goal_to(session, home + (0.3 if k % 2 == 0 else 0.0))
        t0, s0 = time.monotonic(), session.sim_time
        code, message = session.execute_trajectory(goal)
        assert code == SUCCESSFUL, message
        session.command_gripper(0.6 if k % 2 == 0 else 0.0)
        sim += session.sim_time - s0
        wall += time.monotonic() - t0
    assert sim / wall > 2.0, f"{sim:.2f} s of motion took {wall:.2f} s of wall time"


def test_gripper_closes_fully_on_nothing_and_opens(session):
    closed = session.command_gripper(0.8)
    assert closed.gap_m < 0.003 and not closed.stalled
    opened = session.command_gripper(0.0)
    assert opened.gap_m > 0.08 and opened.reached_goal


def test_camera_frame_is_consistent(session):
    frame = session.capture()
    h, w = frame.depth.shape
    assert frame.rgb.shape == (h, w, 3) and frame.segmentation.shape == (h, w)
    assert frame.depth.dtype == np.float32 and np.nanmin(frame.depth) > 0.2
    ids = set(np.unique(frame.segmentation)) & {1, 2}
    assert ids, "the two objects are visible"


@pytest.mark.parametrize("model", ["tof", "mono"])
def test_depth_noise_model_is_applied(model):
    with SimSession(SimSessionConfig(depth_noise=model, noise_seed=3)) as noisy:
        noisy.reset_scene(seed=1, object_set="builtin", n_objects=2)
        frame = noisy.capture()
        ideal = noisy.cell.render().depth
    both = np.isfinite(frame.depth) & np.isfinite(ideal)
    difference = np.abs(frame.depth[both] - ideal[both])
    assert both.mean() > 0.5 and np.median(difference) > 1e-4
