"""cell_controller over `ros2 run` against the PyBullet bridge and a stand-in plan_grasp.

The stand-in (standin_plan_grasp.py, ground-truth SQs + the planner core) replaces the real
grasp_planner_node only because the perception nodes it calls do not exist yet. The test kills
and restarts the planner, then the bridge, in the middle of the run: the controller must keep
going, skip the unreachable grasp the stand-in puts first, and end by itself with a summary.
"""

from __future__ import annotations

import dataclasses
import itertools
import json
import re
import sys
import time
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("rgbsq_msgs", reason="needs the ROS workspace (make test)")

from rgbsq.graph import NodeSpec
from rgbsq.graph.processes import wait_until

ROOT = Path(__file__).resolve().parents[2]
STANDIN = Path(__file__).with_name("standin_plan_grasp.py")
UNREACHABLE_XYZ = np.array([1.5, -1.5, 0.05])


@dataclasses.dataclass(frozen=True)
class ScriptSpec(NodeSpec):
    """A node started as `python SCRIPT --ros-args -p k:=v` (the stand-in is not installed)."""

    script: str = ""

    def command(self) -> list[str]:
        cmd = [sys.executable, self.script, "--ros-args"]
        for key, value in self.parameters.items():
            cmd += ["-p", f"{key}:={str(value).lower() if isinstance(value, bool) else value}"]
        return cmd


def _lines(path: Path) -> list[dict]:
    if not path.is_file():
        return []
    return [json.loads(line) for line in path.read_text().splitlines() if line.strip()]


def _records(path: Path) -> list[dict]:
    return [r for r in _lines(path) if not r.get("summary")]


def _bridge(graph, n_objects: int = 3, **parameters):
    return graph.start(
        NodeSpec(
            "rgbsq_sim_bridge",
            "pybullet_bridge",
            str(ROOT / "params" / "pybullet_bridge.yaml"),
            {
                "initial_object_count": n_objects,
                "initial_seed": 0,
                "camera_rate_hz": 0.5,
                **parameters,
            },
        )
    )


def _standin(graph, **parameters):
    return graph.start(
        ScriptSpec(
            "test",
            "standin_plan_grasp",
            script=str(STANDIN),
            parameters={"unreachable_first": True, **parameters},
        )
    )


def _controller(graph, log: Path, **parameters):
    """cell_controller running one run on its own, logging to ``log``."""
    return graph.start(
        NodeSpec(
            "rgbsq_grasping",
            "cell_controller",
            str(ROOT / "params" / "cell_controller.yaml"),
            {
                "autostart": True,
                "exit_when_done": True,
                "log_file": str(log),
                "plan_timeout_s": 20.0,
                **parameters,
            },
        )
    )


@pytest.mark.slow
def test_controller_survives_restarts_and_skips_unreachable(node_graph, tmp_path):
    log = tmp_path / "picks.jsonl"
    # 6 objects: with plan_while_placing a pick may already hold its next plan when the planner
    # dies, and 3 picks could clear the bin before the bridge restart
    _bridge(node_graph, n_objects=6)
    _standin(node_graph)
    controller = _controller(
        node_graph,
        log,
        max_attempts=6,
        max_rounds=14,
        max_consecutive_failures=5,
        unavailable_timeout_s=60.0,
    )
    # the first pick lands, then the planner dies and comes back
    assert wait_until(lambda: any(r["outcome"] == "success" for r in _records(log)), 120.0), (
        controller.log_tail()
    )
    node_graph.stop(["standin_plan_grasp"])
    time.sleep(3.0)
    n_before = len(_records(log))
    _standin(node_graph)
    assert wait_until(lambda: len(_records(log)) > n_before, 90.0), controller.log_tail()
    # then the bridge dies (mid-motion or between picks) and comes back with a fresh scene
    node_graph.stop(["pybullet_bridge"])
    time.sleep(2.0)
    n_bridge = len(_records(log))
    _bridge(node_graph)
    assert wait_until(lambda: not controller.alive, 200.0), controller.log_tail()
    assert controller.process.returncode == 0, controller.log_tail()

    records, summary = _records(log), [r for r in _lines(log) if r.get("summary")]
    assert len(summary) == 1, controller.log_tail()
    assert len(records) > n_bridge, "no pick after the bridge restart"
    assert summary[0]["stop_reason"], summary
    executed = [r for r in records if r["outcome"] in ("success", "failed")]
    assert sum(r["outcome"] == "success" for r in records) >= 2
    # the unreachable grasp came first every time and was skipped, never executed
    for r in executed:
        assert np.linalg.norm(np.array(r["grasp"]["position"]) - UNREACHABLE_XYZ) > 0.5
        assert r["grasp"]["source"] == "sq"  # the candidate's origin, passed on from PlanGrasp
        skipped = r["extra"]["skipped_grasps"]
        assert any(np.allclose(s["position"], UNREACHABLE_XYZ) for s in skipped), r["extra"]
        # the log keeps what PlanGrasp offered, and which of them was run
        offers = r["extra"]["offered_grasps"]
        np.testing.assert_allclose(offers[0]["position"], UNREACHABLE_XYZ, atol=1e-4)
        run = offers[r["extra"]["chosen_offer"]]
        np.testing.assert_allclose(run["position"], r["grasp"]["position"], atol=1e-4)
        assert run["source"] == r["grasp"]["source"]
        assert r["timings"]["motion"] > 0
    assert summary[0]["attempts"] == len(executed)
    # the log names the true object of every pick, and what was left
    # and, for each object placed, the drop spot it was counted at and its estimated height
    for r in records:
        if r["outcome"] == "success":
            assert r["extra"]["target_object"]["object_name"], r["extra"]
            assert r["extra"]["drop_spot"] in range(9), r["extra"]
            assert 0.0 < r["extra"]["dropped_height_m"] < 0.5, r["extra"]
    assert len(summary[0]["left_in_source_bin"]) == summary[0]["source_left"], summary


@pytest.mark.slow
def test_controller_pushes_when_no_grasp_is_left(node_graph, tmp_path):
    """The planner finds no grasp: the controller pushes a cramped object (at most
    max_pushes_in_a_row times in a row), the object moves, never against the planned
    direction, no pick is counted, and the run ends after max_no_grasp_in_a_row (here 2)
    answers "no grasp" with no push left."""
    log = tmp_path / "picks.jsonl"
    _bridge(node_graph, n_objects=10)
    _standin(node_graph, no_grasps=True)
    controller = _controller(
        node_graph,
        log,
        max_consecutive_failures=6,
        max_pushes_in_a_row=2,
        max_no_grasp_in_a_row=2,
    )
    assert wait_until(lambda: not controller.alive, 240.0), controller.log_tail()
    assert controller.process.returncode == 0, controller.log_tail()
    records = _records(log)
    summary = next(r for r in _lines(log) if r.get("summary"))
    outcomes = [r["outcome"] for r in records]
    assert outcomes[:2] == ["pushed", "pushed"], (outcomes, controller.log_tail())
    # no third push in a row; two answers "no grasp" with nothing moved in between end the run
    assert outcomes[2:] == ["no_grasp", "no_grasp"], outcomes
    assert summary["attempts"] == 0 and summary["stop_reason"].startswith("no grasp left"), summary
    # after each push the arm went home, out of the camera's view, before the next plan
    assert all("arm at home" in r["reason"] for r in records[2:]), [r["reason"] for r in records]
    # every round after one that placed nothing asks for fresh fits
    refits = [r["extra"]["plan_message"].endswith("refit True)") for r in records]
    assert refits == [False, True, True, True], [r["extra"]["plan_message"] for r in records]
    moves = []
    for before, after in itertools.pairwise(records[:3]):
        push = before["extra"]["push"]
        assert before["timings"]["motion"] > 0 and push["distance"] > 0
        # the record says how many pushes were planned and why any before the one run was not
        assert before["extra"]["push_candidates"] >= 1 + len(
            before["extra"]["pushes_unreachable"]
        ), before["extra"]
        assert all(u["why"] for u in before["extra"]["pushes_unreachable"]), before["extra"]
        target = push["instance"]
        p0 = next(d for d in before["extra"]["ground_truth"] if d["instance_id"] == target)
        p1 = next(d for d in after["extra"]["ground_truth"] if d["instance_id"] == target)
        moved = np.subtract(p1["translation"], p0["translation"])[:2]
        along = float(moved @ np.array(push["direction"][:2]))
        # a push the wrong way would move its target about its whole distance backwards; a
        # box the fingers tip over under the press moves its centre back a little (seen with
        # a 6 mm press: about 10 mm of a 35 mm push, once 33 mm; with the 2 mm press the same
        # box slides forwards; `rgbsq eval push --json` measures pushes over seeded scenes)
        assert along > -0.3 * push["distance"], (push, moved)
        moves.append(along)
    # how far a push moves an object is physics (tested in test_grasping_push.py); here the
    # pushes must touch something: some object moved at least a millimetre
    assert max(abs(m) for m in moves) > 0.001, moves


@pytest.mark.slow
def test_one_view_without_objects_does_not_end_the_run_while_objects_are_left(
    node_graph, tmp_path
):
    """The planner finds nothing in the image (a bad frame) but the bin is not empty: the
    controller does not call the bin clear; it asks again and stops on max_no_grasp_in_a_row."""
    log = tmp_path / "picks.jsonl"
    _bridge(node_graph, n_objects=4)
    _standin(node_graph, sees_nothing=True)
    controller = _controller(node_graph, log, max_consecutive_failures=6, max_no_grasp_in_a_row=2)
    assert wait_until(lambda: not controller.alive, 120.0), controller.log_tail()
    assert controller.process.returncode == 0, controller.log_tail()
    outcomes = [r["outcome"] for r in _records(log)]
    summary = next(r for r in _lines(log) if r.get("summary"))
    assert outcomes == ["no_grasp", "no_grasp"], (outcomes, controller.log_tail())
    assert summary["stop_reason"].startswith("no grasp left"), summary


@pytest.mark.slow
def test_the_next_plan_is_asked_for_while_the_object_is_placed(node_graph, tmp_path):
    """plan_while_placing: after a successful pick the next round uses the answer to a request
    sent while the object was still carried, part-way through the transfer move (once the arm
    had left the camera's view; the stand-in saw the object out of the source bin), and waited
    for it no longer than a fresh plan; with the option off, the request comes after the
    object has landed. Two picks from the same seeded scene each way."""
    _bridge(node_graph, n_objects=3)
    _standin(node_graph, unreachable_first=False)
    held_at_request = {}
    for ahead in (True, False):
        log = tmp_path / f"picks_{ahead}.jsonl"
        controller = _controller(
            node_graph,
            log,
            max_attempts=2,
            reset_seed=0,
            reset_object_count=3,
            plan_while_placing=ahead,
        )
        assert wait_until(lambda c=controller: not c.alive, 180.0), controller.log_tail()
        assert controller.process.returncode == 0, controller.log_tail()
        records = _records(log)
        assert [r["outcome"] for r in records] == ["success", "success"], controller.log_tail()
        first, second = (r["extra"] for r in records)
        assert first["plan_sent_ahead"] is False, first  # nothing was placed before it
        assert second["plan_sent_ahead"] is ahead, second
        if ahead:  # sent as soon as the carrying arm had left the source bin's view: during
            # the transfer move, at its last sample when the worker's view check of the path
            # finished only then (seen once on a loaded CI machine)
            assert 0.0 < second["plan_sent_at_transfer"] <= 1.0, second
        assert "in neither bin 0" in first["plan_message"], first["plan_message"]
        held_at_request[ahead] = second["plan_message"]
        node_graph.stop(["cell_controller"])
    # the request sent ahead found the first object out of the source bin: carried, or already
    # placed, since the stand-in reads the scene from the bridge's pose reply, which can come
    # after the release (seen in a fresh-clone CI run: sent at 0.6 of the move, found placed)
    held = re.search(r"target bin (\d+), in neither bin (\d+)", held_at_request[True])
    assert held is not None and int(held[1]) + int(held[2]) == 1, held_at_request
    assert "target bin 1, in neither bin 0" in held_at_request[False], held_at_request


def test_a_home_pose_in_the_cameras_view_is_refused_at_start(node_graph, tmp_path):
    """Every image after a failed pick is taken at home: a home over the source bin would put
    the gripper into each of them, so the controller refuses it with a message, no traceback."""
    from rgbsq.cell import PickConfig, plan_pick
    from rgbsq.sim.config import CellConfig

    cell = CellConfig(robot="off")
    T = np.eye(4)
    T[:3, :3] = np.diag([1.0, -1.0, -1.0])
    T[:3, 3] = cell.source_bin.T_world_bin[:3, 3] + np.array([0.0, 0.0, 0.20])
    q_over_bin = plan_pick(T, 0.05, np.array(PickConfig().home), cell).joints["grasp"]
    controller = _controller(node_graph, tmp_path / "picks.jsonl", home=q_over_bin.tolist())
    assert wait_until(lambda: not controller.alive, 30.0), controller.log_tail()
    log = controller.log_tail()
    assert controller.process.returncode == 1, log
    assert "cannot start" in log and "home joints put the arm in the camera's view" in log, log
    assert "Traceback" not in log, log


@pytest.mark.slow
def test_a_slow_robot_that_reports_progress_is_not_timed_out(node_graph, tmp_path):
    """The bridge runs at a quarter of real time (a loaded CPU, a slowed real arm): every
    trajectory takes about 4x its duration, far beyond duration + action_margin_s (1 s). Its
    feedback keeps coming, so the controller waits and the pick completes."""
    log = tmp_path / "picks.jsonl"
    _bridge(node_graph, n_objects=2, real_time_factor=0.25)
    _standin(node_graph, unreachable_first=False)
    controller = _controller(node_graph, log, max_attempts=1, action_margin_s=1.0)
    assert wait_until(lambda: not controller.alive, 150.0), controller.log_tail()
    records = _records(log)
    assert records, controller.log_tail()
    first = records[0]
    assert "no answer" not in first["reason"], (first, controller.log_tail())
    assert first["outcome"] in ("success", "failed"), first
    assert first["timings"]["motion"] > 4.0, first  # it did move through the whole pick


@pytest.mark.slow
def test_sigint_mid_run_ends_the_run_with_a_summary_and_no_traceback(node_graph, tmp_path):
    """SIGINT (ros2 launch's stop, Ctrl-C) in the middle of a pick: the controller gives up its
    waits, cancels the arm's goal, writes the run's summary and exits 0; ROS is shut down only
    after that, so nothing fails on a dead context."""
    log = tmp_path / "picks.jsonl"
    _bridge(node_graph, n_objects=6)
    _standin(node_graph, unreachable_first=False)
    controller = _controller(node_graph, log, max_attempts=6)
    assert wait_until(lambda: len(_records(log)) >= 1, 120.0), controller.log_tail()
    time.sleep(2.0)  # into the next round's motion
    code = controller.stop(timeout_s=15.0)
    tail = controller.log_tail(200)
    assert code == 0, tail
    assert "Traceback" not in tail, tail
    summary = [r for r in _lines(log) if r.get("summary")]
    assert len(summary) == 1, tail
    assert summary[0]["stop_reason"] == "stopped: shutdown requested", summary
    # a wait the stop cut short says so (not "no answer within ..." of a server that is fine)
    interrupted = [r for r in _records(log) if r["outcome"] == "error"]
    assert all("stopped while waiting" in r["reason"] for r in interrupted), interrupted
    assert "no answer within" not in tail and "no fresh /joint_states" not in tail, tail


def test_the_carried_object_bounds_the_grasped_sq_and_the_column_below_it():
    from rgbsq.cell.arm_view import UNKNOWN_HELD_RADIUS_M
    from rgbsq_grasping.cell_controller import _held_object

    T_world_grasp = np.eye(4)
    T_world_grasp[:3, :3] = np.diag([1.0, -1.0, -1.0])  # pointing down
    T_world_grasp[:3, 3] = [0.4, -0.28, 0.16]
    floor_z = 0.01
    scene = [  # a cap seen from above: the fit shows only the top of an upright bottle
        {"instance_id": 3, "scales": [0.012, 0.012, 0.006], "translation": [0.4, -0.28, 0.165]},
        {"instance_id": 5, "scales": [0.03, 0.03, 0.03], "translation": [0.2, -0.2, 0.04]},
    ]
    held = _held_object(T_world_grasp, 3, scene, floor_z)
    depth = held.points_tcp[:, 2]  # along the approach: down
    assert depth.max() == pytest.approx(0.16 - floor_z + 0.02, abs=1e-9)  # to the floor + margin
    assert np.abs(held.points_tcp[:, :2]).max() >= 0.04  # wider than the cap below it
    unknown = _held_object(T_world_grasp, 7, scene, floor_z)
    assert np.linalg.norm(unknown.points_tcp, axis=1).max() >= UNKNOWN_HELD_RADIUS_M


def test_objects_in_neither_bin_are_named_with_their_position():
    from geometry_msgs.msg import Point, Pose

    from rgbsq_grasping.cell_controller import outside_both_bins
    from rgbsq_msgs.srv import GetObjectPoses

    reply = GetObjectPoses.Response(
        object_names=["builtin/cup", "builtin/egg", "builtin/ball"],
        poses=[
            Pose(position=Point(x=x, y=y, z=z))
            for x, y, z in ((0.4, -0.28, 0.05), (0.1, 0.02, 0.03), (0.4, 0.28, 0.05))
        ],
        in_source_bin=[True, False, False],
        in_target_bin=[False, False, True],
    )
    assert outside_both_bins(reply) == [
        {"name": "builtin/egg", "position": pytest.approx([0.1, 0.02, 0.03])}
    ]
