"""cell_controller: plan a grasp, pick, place in the target bin, repeat until the bin is clear.

Uses       plan_grasp (rgbsq_msgs/srv/PlanGrasp)            [planner_mode = service]
           sim/get_object_poses (GetObjectPoses)            [bin counts, placement check, GT]
           sim/reset_scene (ResetScene)                     [only when reset_seed >= 0]
           scaled_joint_trajectory_controller/follow_joint_trajectory (FollowJointTrajectory)
           robotiq_gripper_controller/gripper_cmd (ParallelGripperCommand)
           /joint_states, camera/color/image_raw (only when snapshot_dir is set)
Serves     ~/start (std_srvs/Trigger): start a run (or autostart: true)
Publishes  ~/picks (std_msgs/String): one JSON PickRecord per line, as also written to log_file
           ~/summary (std_msgs/String, latched): the JSON summary of the last run

With plan_while_placing (the default) the next round's plan_grasp request is sent as soon as
the arm is above the target bin, so the next image, fitting and planning overlap the lowering,
release and retreat; a round whose pick did not succeed waits for that answer and drops it.

The run loop lives on a worker thread; every service/action call waits on its future with a
timeout (never spin_until_future_complete inside a callback), so a planner or bridge that dies
mid-run costs a timeout and a retry, not a hang. The pick sequence itself is ROS-free
(:mod:`rgbsq.cell`).
"""

from __future__ import annotations

import dataclasses
import json
import signal
import threading
import time
from concurrent.futures import Future, ThreadPoolExecutor
from pathlib import Path

import numpy as np
import rclpy
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.duration import Duration
from rclpy.exceptions import ParameterException
from rclpy.executors import ExternalShutdownException, MultiThreadedExecutor
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, qos_profile_sensor_data
from rclpy.signals import SignalHandlerOptions
from sensor_msgs.msg import Image, JointState
from std_msgs.msg import String
from std_srvs.srv import Trigger
from trajectory_msgs.msg import JointTrajectory as JointTrajectoryMsg
from trajectory_msgs.msg import JointTrajectoryPoint

from rgbsq.cell import (
    PLACEMENT_SETTLE_S,
    TIME_KEYS,
    Budget,
    PickConfig,
    PickRecord,
    RunState,
    UnreachableGraspError,
    append_record,
    bucket_timings,
    held_after_close,
    offered_grasps,
    place_spots,
    placed,
    plan_move,
    plan_pick,
    plan_retreat_up,
    read_until,
    stage_details,
)
from rgbsq.cell.arm_view import HeldObject, SourceBinView
from rgbsq.cell.attribution import object_at_grasp
from rgbsq.cell.drop_spots import DropSpotLedger, dropped_height
from rgbsq.cell.retry import FailedGrasp, untried_first
from rgbsq.errors import ConfigError, RgbsqError
from rgbsq.robot import gripper as grp
from rgbsq.robot import ur5e
from rgbsq.rosconv import (
    finite_xyz_or_empty,
    image_to_numpy,
    msg_to_superquadric,
    pose_to_matrix,
)
from rgbsq.sim.config import CellConfig
from rgbsq_grasping.action_client import RaceFreeActionClient
from rgbsq_grasping.joint_state_listener import JointStateListener
from rgbsq_msgs.action import FollowJointTrajectory, ParallelGripperCommand
from rgbsq_msgs.srv import GetObjectPoses, PlanGrasp, ResetScene

#: after SIGINT / SIGTERM, how long the run may take to wind down before ROS shuts down [s]
SHUTDOWN_WAIT_S = 5.0


def outside_both_bins(poses) -> list[dict]:
    """Objects of a GetObjectPoses reply in neither bin: [{"name", "position" (3,) world [m]}]
    (dropped during the transfer, bounced off the target bin, pushed over a wall)."""
    return [
        {"name": str(name), "position": [float(v) for v in (p.x, p.y, p.z)]}
        for name, p, src, tgt in zip(
            poses.object_names,
            (pose.position for pose in poses.poses),
            poses.in_source_bin,
            poses.in_target_bin,
            strict=True,
        )
        if not src and not tgt
    ]


class Unavailable(RuntimeError):
    """A service or action server did not answer in time."""


@dataclasses.dataclass(frozen=True)
class PendingPlan:
    """A plan_grasp request sent ahead (plan_while_placing): its future and when it was sent
    (time.monotonic() [s])."""

    future: object
    requested: float


@dataclasses.dataclass(frozen=True)
class PlanAnswer:
    """One round's plan: the PlanGrasp reply as the controller uses it.

    candidates: [(T_world_tcp (4, 4), width [m], instance id, source)], best first;
    scene / ground_truth: SQ dicts (fitted / true, source bin); timings: perception, fitting,
    planning [s]; stages: the finer stage breakdown {"perception/masks": s, ...};
    requested: time.monotonic() when the request was sent [s]; prefetched: it was sent during
    the previous pick's place (plan_while_placing); wait_s: how long the round waited for it,
    from the round's start (in simulation this includes reading the true SQs) [s];
    unsegmented: (N, 3) world [m], the bin content in no instance the plan avoided (for pushes
    with push_avoids_unsegmented; empty with the oracle or when the planner keeps none).
    """

    success: bool
    message: str
    candidates: list
    scene: list
    timings: dict
    ground_truth: list
    stages: dict
    requested: float
    prefetched: bool = False
    wait_s: float = 0.0
    unsegmented: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros((0, 3)))


def _frange(low: float, high: float) -> list[FloatingPointRange]:
    return [FloatingPointRange(from_value=low, to_value=high, step=0.0)]


def _irange(low: int, high: int) -> list[IntegerRange]:
    return [IntegerRange(from_value=low, to_value=high, step=1)]


# name: (default, description, range or None)
_FLOAT_PARAMS = {
    "standoff": (0.10, "pre-grasp distance along -approach [m]", (0.0, 0.5)),
    "lift": (0.15, "least lift height along world +z after closing [m]", (0.0, 0.5)),
    "safe_height": (
        0.30,
        "TCP world z above the pre-grasp and at the lift end, above the bin walls [m]",
        (0.0, 1.0),
    ),
    "transfer_height": (
        0.32,
        "TCP height above the target bin floor while carrying [m]",
        (0.05, 1.0),
    ),
    "place_height": (0.20, "TCP height above the target bin floor at release [m]", (0.0, 1.0)),
    "place_spread": (
        0.5,
        "the drop spots' grid spans this fraction of the target bin's inner length and width",
        (0.0, 0.9),
    ),
    "velocity_scale": (0.6, "fraction of the joint speed limits for free moves", (0.001, 1.0)),
    "acceleration_scale": (0.6, "fraction of the joint acceleration limits", (0.001, 1.0)),
    "approach_velocity_scale": (0.2, "speed fraction for descend/lift/lower", (0.001, 1.0)),
    "trajectory_dt": (0.02, "sample step of the trajectories sent [s]", (0.001, 0.1)),
    "branch_tol_rad": (
        1.0,
        "max joint change between pre-grasp, grasp and lift [rad]",
        (0.01, 3.14),
    ),
    "open_margin": (0.0, "extra opening over the planner's width [m]", (0.0, 0.085)),
    "arm_wall_margin": (
        0.005,
        "on the straight moves near the bins the forearm and wrists stay this far from the bin "
        "walls, or the grasp is unreachable and the next one is taken [m]",
        (0.0, 0.05),
    ),
    "min_held_gap": (0.004, "gap after closing above which something is held [m]", (0.0, 0.085)),
    "grip_force": (100.0, "closing force [N]", (20.0, 235.0)),
    "grip_speed": (0.10, "per-finger closing speed [m/s]", (0.02, 0.15)),
    "plan_timeout_s": (120.0, "max wait for one plan_grasp answer [s]", (1.0, 3600.0)),
    "service_timeout_s": (10.0, "max wait for a sim service answer [s]", (0.5, 600.0)),
    "view_margin_px": (
        25.0,
        "an arm point projected this close to the source bin's image region counts as hiding "
        "it [px]: the prefetch waits until no point does, a fresh plan request with the arm in "
        "view first moves home, and a home pose in view is refused at start",
        (0.0, 200.0),
    ),
    "placement_settle_s": (
        PLACEMENT_SETTLE_S,
        "after the release, how long the target bin count may take to go up (an object still "
        "falling, rolling or sliding off a finger) before the pick counts as failed [s]",
        (0.0, 30.0),
    ),
    "action_margin_s": (
        10.0,
        "wait for an action result beyond its duration, and beyond its last feedback [s]",
        (0.5, 600.0),
    ),
    "wait_for_server_s": (2.0, "one wait for a server before a retry [s]", (0.1, 60.0)),
    "unavailable_timeout_s": (
        120.0,
        "end the run after a server is missing this long [s]",
        (1.0, 3600.0),
    ),
}
_INT_PARAMS = {
    "place_columns": (
        3,
        "drop spots along the target bin's x; each pick takes the next spot (1 x 1: the centre)",
        (1, 10),
    ),
    "place_rows": (3, "drop spots along the target bin's y", (1, 10)),
    "max_attempts": (30, "picks the arm may try in one run", (1, 10000)),
    "max_rounds": (60, "planning rounds in one run (attempts + skipped)", (1, 10000)),
    "max_consecutive_failures": (
        6,
        "stop after this many rounds in a row without a placed object",
        (1, 1000),
    ),
    "max_no_grasp_in_a_row": (
        4,
        "stop after this many planning rounds in a row with no grasp and no possible push",
        (1, 1000),
    ),
    "reset_seed": (
        -1,
        "sim/reset_scene with this seed at the start of a run (-1 = no reset)",
        (-1, 2**31 - 1),
    ),
    "reset_object_count": (10, "objects of that reset", (0, 40)),
    "max_pushes_in_a_row": (
        3,
        "when no grasp is left, push an object off a wall / neighbour up to this often in a row "
        "(0 = never)",
        (0, 10),
    ),
}
_STR_PARAMS = {
    "cell_config": ("", "YAML of rgbsq.sim.config.CellConfig ('' = defaults): base pose, bins"),
    "planner_mode": (
        "service",
        "service: call plan_grasp | ground_truth: plan on the true SQs (oracle)",
    ),
    "oracle_planner": (
        "sq",
        "planner core of ground_truth mode: sq | obb | obb_top | centroid",
    ),
    "log_file": ("", "append one JSON line per pick (and the summary) here ('' = stdout only)"),
    "snapshot_dir": ("", "save the camera image each grasp was planned from here ('' = off)"),
    "reset_object_set": ("builtin", "object set of that reset: builtin | random_urdfs | a folder"),
}
_BOOL_PARAMS = {
    "push_avoids_unsegmented": (
        False,
        "pushes keep clear of the bin content in no instance that plan_grasp returns "
        "(PlanGrasp.unsegmented): the gripper must not touch it and the pushed object must not "
        "be dragged into it; off by default: it changed which push the baselines chose and a "
        "centroid-planner graph run then stopped early in 4 of 8 scenes (README)",
    ),
    "autostart": (False, "start a run as soon as the node is up (else call ~/start)"),
    "exit_when_done": (False, "shut the node down after the first run"),
    "check_placement": (
        True,
        "use sim/get_object_poses for bin counts and placement (simulation)",
    ),
    "record_ground_truth": (True, "store the true SQs in each pick record (evaluation)"),
    "go_home": (True, "move to the home joints at the start and end of a run"),
    "plan_while_placing": (
        True,
        "ask plan_grasp for the next pick as soon as the carrying arm has left the camera's "
        "view of the source bin during the transfer move (measured joints against the arm's "
        "geometry, see view_margin_px), so perception, fitting and planning run while the "
        "object is carried, lowered and released; the answer is used only when the pick "
        "succeeds (else it is awaited, dropped and the next round plans anew); false: plan "
        "only when the pick has ended",
    ),
    "clear_view_after_failure": (
        True,
        "after a round that leaves the arm over the source bin (failed, pushed, error), move to "
        "the home joints (straight up out of the bin first) before the next image, so the arm "
        "hides nothing; the run stops when the arm cannot get out of the view",
    ),
}


class CellController(Node):
    """Pick-and-place loop over plan_grasp and the arm/gripper actions."""

    def __init__(self, **kwargs) -> None:
        super().__init__("cell_controller", **kwargs)
        d = ParameterDescriptor
        for name, (default, text, rng) in _FLOAT_PARAMS.items():
            self.declare_parameter(
                name, default, d(description=text, floating_point_range=_frange(*rng))
            )
        for name, (default, text, rng) in _INT_PARAMS.items():
            self.declare_parameter(name, default, d(description=text, integer_range=_irange(*rng)))
        for name, (default, text) in {**_STR_PARAMS, **_BOOL_PARAMS}.items():
            self.declare_parameter(name, default, d(description=text))
        self.declare_parameter(
            "home", [float(v) for v in ur5e.Q_HOME], d(description="home joint angles (6) [rad]")
        )
        p = lambda n: self.get_parameter(n).value  # noqa: E731
        self.p = p
        cell_path = p("cell_config")
        self.cell = CellConfig.from_yaml(cell_path) if cell_path else CellConfig()
        self.pick_config = PickConfig(
            **{n: p(n) for n in PickConfig.field_names() if n != "home"}, home=tuple(p("home"))
        )
        self._slow_config = dataclasses.replace(
            self.pick_config, velocity_scale=self.pick_config.approach_velocity_scale
        )
        self.budget = Budget(
            p("max_attempts"),
            p("max_rounds"),
            p("max_consecutive_failures"),
            p("max_no_grasp_in_a_row"),
        )
        if p("planner_mode") not in ("service", "ground_truth"):
            raise ValueError(
                f"planner_mode must be service or ground_truth, got {p('planner_mode')!r}"
            )
        self._view = SourceBinView.of(self.cell, p("view_margin_px"))
        # finds a transfer move's clear sample while the arm approaches, grasps and lifts
        self._view_pool = ThreadPoolExecutor(max_workers=1, thread_name_prefix="view_check")
        if self._view.arm_hides_bin(np.array(p("home"))):
            raise ConfigError(
                "the home joints put the arm in the camera's view of the source bin (every image "
                "taken there would show it): choose another home, or a smaller view_margin_px"
            )
        self._oracle = None
        if p("planner_mode") == "ground_truth":
            from rgbsq.cell.oracle import make_planner

            self._oracle = make_planner(p("oracle_planner"), p("standoff"), min(p("lift"), 0.10))

        group = ReentrantCallbackGroup()
        self._plan_client = self.create_client(PlanGrasp, "plan_grasp", callback_group=group)
        self._poses_client = self.create_client(
            GetObjectPoses, "sim/get_object_poses", callback_group=group
        )
        self._reset_client = self.create_client(
            ResetScene, "sim/reset_scene", callback_group=group
        )
        self._arm = RaceFreeActionClient(
            self,
            FollowJointTrajectory,
            "scaled_joint_trajectory_controller/follow_joint_trajectory",
            callback_group=group,
        )
        self._gripper = RaceFreeActionClient(
            self,
            ParallelGripperCommand,
            "robotiq_gripper_controller/gripper_cmd",
            callback_group=group,
        )
        self._lock = threading.Lock()
        self._joints: tuple[float, np.ndarray, float] | None = None  # (stamp, q, knuckle)
        self._image: tuple[float, np.ndarray] | None = None
        # (its own node and executor: see joint_state_listener)
        self._joint_listener = JointStateListener(self, self._on_joints)
        if p("snapshot_dir"):
            self.create_subscription(
                Image,
                "camera/color/image_raw",
                self._on_image,
                qos_profile_sensor_data,
                callback_group=group,
            )
        self._picks_pub = self.create_publisher(String, "~/picks", 50)
        latched = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL)
        self._summary_pub = self.create_publisher(String, "~/summary", latched)
        self.create_service(Trigger, "~/start", self._on_start, callback_group=group)
        self._stop = threading.Event()
        self.finished = threading.Event()
        self._worker: threading.Thread | None = None
        self._prefetch: PendingPlan | None = None  # plan_grasp sent during the last place
        self._refit_next = False  # the next plan fits every object afresh (PlanGrasp.refit)
        if p("autostart"):
            self._launch()
        self.get_logger().info(
            f"ready (planner_mode={p('planner_mode')}, autostart={p('autostart')})"
        )

    # -- inputs --------------------------------------------------------------------------------
    def _on_joints(self, msg: JointState) -> None:
        names = list(msg.name)
        if not all(n in names for n in ur5e.JOINT_NAMES):
            return
        q = np.array([msg.position[names.index(n)] for n in ur5e.JOINT_NAMES])
        knuckle = (
            msg.position[names.index(grp.KNUCKLE_JOINT_NAME)]
            if grp.KNUCKLE_JOINT_NAME in names
            else float("nan")
        )
        with self._lock:
            self._joints = (time.monotonic(), q, float(knuckle))

    def _on_image(self, msg: Image) -> None:
        try:
            rgb = image_to_numpy(msg)
        except Exception:  # a bad frame is not fatal
            return
        with self._lock:
            self._image = (time.monotonic(), rgb)

    def _on_start(self, request, response):
        if self._worker is not None and self._worker.is_alive():
            response.success, response.message = False, "a run is already in progress"
        else:
            self._launch()
            response.success, response.message = True, "run started"
        return response

    def _launch(self) -> None:
        self.finished.clear()
        self._worker = threading.Thread(target=self._run_safely, name="cell_run", daemon=True)
        self._worker.start()

    # -- waiting helpers (worker thread only) --------------------------------------------------
    def _wait(self, future, timeout_s: float, what: str, last_progress=None, on_poll=None):
        """The future's result, or Unavailable after ``timeout_s`` [s]; ``last_progress``: a
        callable giving the time.monotonic() of the last feedback, each of which extends the
        wait by action_margin_s (a slowed simulator or robot is not a dead one); ``on_poll``:
        called every 50 ms while waiting."""
        done = threading.Event()
        future.add_done_callback(lambda _: done.set())
        deadline = time.monotonic() + timeout_s
        while not done.wait(0.05):
            if on_poll is not None:
                on_poll()
            limit = deadline
            if last_progress is not None and last_progress() is not None:
                limit = max(deadline, last_progress() + self.p("action_margin_s"))
            if self._stop.is_set():
                raise Unavailable(f"{what}: stopped while waiting (the run is ending)")
            if time.monotonic() > limit:
                raise Unavailable(f"{what}: no answer within {timeout_s:.1f} s")
        if future.exception() is not None:
            raise Unavailable(f"{what} failed: {future.exception()}")
        return future.result()

    def _retrying(self, what: str, call):
        """Run ``call()`` until it does not raise Unavailable, for up to unavailable_timeout_s."""
        deadline = time.monotonic() + self.p("unavailable_timeout_s")
        warned = False
        while True:
            try:
                return call()
            except Unavailable as error:
                if self._stop.is_set() or time.monotonic() > deadline:
                    raise
                if not warned:
                    self.get_logger().warn(f"{what}: {error}; retrying")
                    warned = True
                time.sleep(0.5)

    def _service(self, client, request, timeout_s: float):
        if not client.wait_for_service(timeout_sec=self.p("wait_for_server_s")):
            raise Unavailable(f"service {client.srv_name} is not available")
        future = client.call_async(request)
        try:
            return self._wait(future, timeout_s, f"service {client.srv_name}")
        except Unavailable:
            client.remove_pending_request(future)
            raise

    def _action(self, client, goal, timeout_s: float, name: str, on_poll=None):
        if not client.wait_for_server(timeout_sec=self.p("wait_for_server_s")):
            raise Unavailable(f"action {name} is not available")
        progress: list[float] = []

        def on_feedback(_msg) -> None:
            progress.append(time.monotonic())
            del progress[:-1]

        handle = self._wait(
            client.send_goal_async(goal, feedback_callback=on_feedback),
            self.p("service_timeout_s"),
            name,
        )
        if not handle.accepted:
            return None
        try:
            return self._wait(
                handle.get_result_async(),
                timeout_s,
                name,
                last_progress=lambda: progress[-1] if progress else None,
                on_poll=on_poll,
            )
        except Unavailable:
            handle.cancel_goal_async()
            raise

    def _current(
        self, max_age_s: float = 1.0, newer_than: float | None = None
    ) -> tuple[np.ndarray, float]:
        """Latest (arm joints (6,), knuckle) no older than max_age_s, or received after
        ``newer_than`` (time.monotonic()) when given."""
        deadline = time.monotonic() + self.p("unavailable_timeout_s")
        while True:
            with self._lock:
                js = self._joints
            fresh = js is not None and (
                js[0] > newer_than
                if newer_than is not None
                else time.monotonic() - js[0] < max_age_s
            )
            if fresh:
                return js[1].copy(), js[2]
            if self._stop.is_set():
                raise Unavailable("stopped while waiting for /joint_states (the run is ending)")
            if time.monotonic() > deadline:
                raise Unavailable("no fresh /joint_states (is the bridge or driver running?)")
            time.sleep(0.05)

    # -- robot commands ------------------------------------------------------------------------
    def _send_trajectory(self, traj, on_poll=None) -> tuple[bool, str]:
        msg = JointTrajectoryMsg(joint_names=list(traj.joint_names))
        for t, q, v in zip(traj.times, traj.positions, traj.velocities, strict=True):
            if t <= 1e-9:  # like a JTC, the controller starts from the measured state
                continue
            point = JointTrajectoryPoint(positions=[float(x) for x in q])
            point.velocities = [float(x) for x in v]
            point.time_from_start = Duration(seconds=float(t)).to_msg()
            msg.points.append(point)
        goal = FollowJointTrajectory.Goal(trajectory=msg)
        wrapped = self._action(
            self._arm,
            goal,
            traj.duration + self.p("action_margin_s"),
            "follow_joint_trajectory",
            on_poll=on_poll,
        )
        if wrapped is None:
            return False, "trajectory goal rejected"
        result = wrapped.result
        if result.error_code != FollowJointTrajectory.Result.SUCCESSFUL:
            return False, f"trajectory error {result.error_code}: {result.error_string}"
        return True, ""

    def _move_to(self, q_goal: np.ndarray) -> tuple[bool, str, float]:
        q, _ = self._current()
        if np.max(np.abs(q - q_goal)) < 1e-3:
            return True, "", 0.0
        traj = plan_move(q, q_goal, self.pick_config)
        ok, why = self._send_trajectory(traj)
        return ok, why, traj.duration

    def _gripper_to(self, knuckle: float) -> tuple[bool, float, str]:
        goal = ParallelGripperCommand.Goal()
        goal.command.name = [grp.KNUCKLE_JOINT_NAME]
        goal.command.position = [float(knuckle)]
        goal.command.velocity = [float(self.p("grip_speed"))]
        goal.command.effort = [float(self.p("grip_force"))]
        wrapped = self._action(self._gripper, goal, self.p("action_margin_s") + 5.0, "gripper_cmd")
        if wrapped is None:
            return False, float("nan"), "gripper goal rejected"
        state = wrapped.result.state
        return True, float(state.position[0]) if state.position else float("nan"), ""

    # -- simulator services --------------------------------------------------------------------
    def _object_states(self):
        response = self._service(
            self._poses_client, GetObjectPoses.Request(), self.p("service_timeout_s")
        )
        if not response.success:
            raise Unavailable(f"get_object_poses: {response.message}")
        return response

    def _counts(self) -> tuple[int, int] | None:
        if not self.p("check_placement"):
            return None
        r = self._retrying("sim/get_object_poses", self._object_states)
        return int(sum(r.in_source_bin)), int(sum(r.in_target_bin))

    # -- the run -------------------------------------------------------------------------------
    def _run_safely(self) -> None:
        try:
            self._run()
        except Exception as error:  # the node must survive a failed run
            self.get_logger().error(f"run ended by an error: {error}")
            self._publish_summary({"summary": True, "stop_reason": f"error: {error}"})
        finally:
            self.finished.set()

    def _emit(self, record: PickRecord) -> None:
        line = record.to_json_line()
        if self.p("log_file"):
            append_record(self.p("log_file"), record)
        self._picks_pub.publish(String(data=line))
        print(line, flush=True)

    def _publish_summary(self, summary: dict) -> None:
        line = json.dumps(summary)
        if self.p("log_file"):
            path = Path(self.p("log_file"))
            path.parent.mkdir(parents=True, exist_ok=True)
            with open(path, "a", encoding="utf-8") as fh:
                fh.write(line + "\n")
        self._summary_pub.publish(String(data=line))
        print(line, flush=True)
        self.get_logger().info(f"run summary: {line}")

    def _run(self) -> None:
        state = RunState(self.budget)
        started = time.monotonic()
        objects_at_start = None
        if self.p("reset_seed") >= 0:
            request = ResetScene.Request(
                seed=int(self.p("reset_seed")),
                object_set=self.p("reset_object_set"),
                object_count=int(self.p("reset_object_count")),
            )
            reply = self._retrying(
                "sim/reset_scene", lambda: self._service(self._reset_client, request, 120.0)
            )
            self.get_logger().info(f"reset_scene: {reply.message}")
        if self.p("go_home"):
            self._retrying("home", lambda: self._move_to(np.array(self.p("home"))))
        counts = self._counts()
        if counts is not None:
            objects_at_start = counts[0]
        self._pushes_in_a_row = 0
        self._streak_pushes: list = []  # pushes since a grasp was last found (no repeats first)
        self._failed_grasps: list = []  # failed grasps since the last success (tried last)
        self._empty_answers = 0
        self._drop_spots = DropSpotLedger(place_spots(self.cell, self.pick_config))
        while True:
            reason = state.stop_reason()
            if reason:
                break
            try:
                counts = self._counts()
            except Unavailable as error:  # shutdown between rounds, or the bridge stayed away
                state.finish(self._unavailable_reason(error))
                break
            if counts is not None and counts[0] == 0:
                state.finish("bin clear: no object left in the source bin")
                break
            try:  # every round plans on all objects: instance ids are new in every image, so
                # a failed object is not named by its id; rgbsq.cell.retry orders its grasps last
                record = self._round(state.rounds + 1, counts)
            except Unavailable as error:
                state.finish(self._unavailable_reason(error))
                break
            except Exception as error:  # a fault inside one round (seen: an rclpy executor race
                # in list.remove): that round is an error, the run goes on from where the arm is
                if not rclpy.ok():
                    raise
                self.get_logger().error(f"round {state.rounds + 1} failed: {error!r}")
                record = PickRecord(
                    state.rounds + 1,
                    0,
                    {},
                    dict.fromkeys(TIME_KEYS, 0.0),
                    "error",
                    f"round failed: {error!r}",
                )
                try:
                    self._gripper_safe(0.0)
                except Exception as gripper_error:
                    self.get_logger().error(f"could not open the gripper: {gripper_error!r}")
            if record is None:  # planner says the bin is empty
                state.finish("bin clear: the planner sees no objects")
                break
            self._emit(record)
            state.record(record.outcome)
            self._refit_next = record.outcome != "success"
            if record.outcome in ("failed", "pushed", "error") and not self._clear_view():
                state.finish("the arm is stuck in the camera's view (moves home blocked)")
                break
            if record.outcome != "success":  # the image sent ahead may not show what is left
                self._drop_prefetch()
        if self.p("go_home"):
            try:
                self._move_to(np.array(self.p("home")))
            except Unavailable as error:
                self.get_logger().warn(f"could not go home at the end: {error}")
        self._drop_prefetch()  # a request sent ahead of a round that never came (budget spent)
        final = None
        try:
            if self.p("check_placement"):
                final = self._retrying("sim/get_object_poses", self._object_states)
        except Unavailable:
            pass
        summary = {"summary": True, **state.summary(), "wall_s": time.monotonic() - started}
        summary["objects_at_start"] = objects_at_start
        if final is not None:
            summary["source_left"] = int(sum(final.in_source_bin))
            summary["target_count"] = int(sum(final.in_target_bin))
            summary["left_in_source_bin"] = sorted(
                str(name)
                for name, inside in zip(final.object_names, final.in_source_bin, strict=True)
                if inside
            )
            summary["outside_bins"] = sorted(o["name"] for o in outside_both_bins(final))
        self._publish_summary(summary)

    def _unavailable_reason(self, error: Unavailable) -> str:
        """The stop reason of a run that a missing answer ended: a requested shutdown, or a
        server that stayed away for unavailable_timeout_s."""
        return "stopped: shutdown requested" if self._stop.is_set() else f"gave up: {error}"

    def _out_of_view(self) -> None:
        """Before a fresh plan request (whose image is taken after it): an arm that hides part
        of the source bin from the camera moves home first (the home joints were checked out
        of the view at start)."""
        try:
            q, _ = self._current()
            if not self._view.arm_hides_bin(q):
                return
            self.get_logger().warn(
                "the arm hides part of the source bin from the camera: moving home before the "
                "next image"
            )
            ok, why, _duration = self._move_to(np.array(self.p("home")))
        except Unavailable as error:  # the request below waits for what is missing
            self.get_logger().warn(f"could not check or clear the camera's view: {error}")
            return
        if not ok:
            self.get_logger().error(f"could not move out of the camera's view: {why}")

    def _clear_view(self) -> bool:
        """Move to the home joints (out of the camera's view) when clear_view_after_failure:
        a failed pick, a push or an error leaves the arm above the source bin, where it hides
        the very object it just dropped or pushed from the next image. From low in the bin (a
        blocked descent) the arm first goes straight up to safe_height, then home; a blocked
        move home is tried once more, slowly, from where the arm stopped. False when the arm
        is known to be still in the view (its moves were blocked): the next image would show the
        gripper, and its points would be fitted as an object and planned for."""
        if not self.p("clear_view_after_failure"):
            return True
        try:
            q, _ = self._current(newer_than=time.monotonic())
            retreat = plan_retreat_up(q, self.cell, self.pick_config)
            if retreat is not None:
                ok, why = self._send_trajectory(retreat)
                if not ok:
                    self.get_logger().warn(f"straight retreat out of the bin failed: {why}")
            ok, why, _duration = self._move_to(np.array(self.p("home")))
            if not ok:
                q, _ = self._current(newer_than=time.monotonic())
                ok, why = self._send_trajectory(
                    plan_move(q, np.array(self.p("home")), self._slow_config)
                )
        except Unavailable as error:  # a server is away: the next round waits for it
            self.get_logger().warn(f"could not clear the camera's view: {error}")
            return True
        if not ok:
            self.get_logger().error(f"could not clear the camera's view: {why}")
        return ok

    def _plan(self, target: int) -> PlanAnswer:
        """This round's plan: the answer to the request sent during the last place when there
        is one (plan_while_placing), else a fresh plan_grasp call (or the oracle)."""
        t0 = time.perf_counter()
        requested = time.monotonic()
        gt_dicts = []
        if self._oracle is not None or (
            self.p("check_placement") and self.p("record_ground_truth")
        ):
            poses = self._retrying("sim/get_object_poses", self._object_states)
            gt, names = {}, {}
            for i, name, m, src in zip(
                poses.instance_ids,
                poses.object_names,
                poses.ground_truth,
                poses.in_source_bin,
                strict=True,
            ):
                if src:
                    gt[int(i)], names[int(i)] = msg_to_superquadric(m), str(name)
            gt_dicts = [
                {"instance_id": i, "object_name": names[i], **sq.to_dict()} for i, sq in gt.items()
            ]
        if self._oracle is not None:
            from rgbsq.cell.oracle import plan_on_ground_truth

            q, _ = self._current()
            result = plan_on_ground_truth(gt, self.cell, q, self._oracle, target)
            timings = {"perception": 0.0, "fitting": 0.0, "planning": time.perf_counter() - t0}
            cands = [(c.T_world_tcp, c.opening, c.instance_id, c.source) for c in result.ranked]
            msg = "ground-truth SQs (oracle)" if cands else "nothing reachable on the true SQs"
            if not gt:
                msg = "no objects"
            scene = [dict(d) for d in gt_dicts]
            return PlanAnswer(bool(cands), msg, cands, scene, timings, gt_dicts, {}, requested)
        response, pending = None, self._take_prefetch() if target == 0 else None
        if pending is not None:
            try:
                response = self._prefetched_answer(pending)
                requested = pending.requested
            except Unavailable as error:
                if self._stop.is_set():
                    raise
                self.get_logger().warn(f"{error}; planning anew")
        prefetched = response is not None
        if response is None:
            self._out_of_view()
            # after a round that placed nothing, the fits of the unchanged view led nowhere
            request = PlanGrasp.Request(target_instance_id=int(target), refit=self._refit_next)
            response = self._retrying(
                "plan_grasp",
                lambda: self._service(self._plan_client, request, self.p("plan_timeout_s")),
            )
        wall = time.perf_counter() - t0
        stages = [(s.stage, s.seconds) for s in response.timings]
        timings = (
            bucket_timings(stages)
            if stages
            else {"perception": 0.0, "fitting": 0.0, "planning": wall}
        )
        scene = []
        for m in response.scene.superquadrics:
            try:
                scene.append(
                    {
                        "instance_id": int(m.instance_id),
                        "fit_quality": m.fit_quality,
                        **msg_to_superquadric(m).to_dict(),
                    }
                )
            except Exception:
                continue
        cands = []
        if response.success:
            for g in [response.grasp, *response.alternatives]:
                cands.append(
                    (
                        pose_to_matrix(g.tcp_pose.pose),
                        float(g.width),
                        int(g.target_instance_id),
                        str(g.source),
                    )
                )
        details = {k: round(v, 4) for k, v in stage_details(stages).items()}
        return PlanAnswer(
            response.success,
            response.message,
            cands,
            scene,
            timings,
            gt_dicts,
            details,
            requested,
            prefetched=prefetched,
            wait_s=wall,
            unsegmented=finite_xyz_or_empty(response.unsegmented),
        )

    def _start_prefetch(self) -> None:
        """Send the next round's plan_grasp request now (plan_while_placing; the carrying arm
        is out of the camera's view); a planner not up yet is simply not asked."""
        if not self._prefetch_wanted() or not self._plan_client.service_is_ready():
            return
        request = PlanGrasp.Request(target_instance_id=0)
        self._prefetch = PendingPlan(self._plan_client.call_async(request), time.monotonic())

    def _prefetch_wanted(self) -> bool:
        """Whether a plan request may still be sent ahead in this round (plan_while_placing,
        a planner service rather than the oracle, none sent yet)."""
        return self.p("plan_while_placing") and self._oracle is None and self._prefetch is None

    def _prefetch_if_clear(self, extra: dict, progress: float, held: HeldObject | None) -> None:
        """Send the next plan request now if neither the measured arm nor the object it carries
        (``held``) hides the source bin; ``progress``: how far through the transfer move (0..1),
        recorded with the request."""
        if not self._prefetch_wanted():
            return
        with self._lock:
            js = self._joints
        if js is None or self._view.arm_hides_bin(js[1], held):
            return
        self._start_prefetch()
        if self._prefetch is not None:
            extra["plan_sent_at_transfer"] = round(float(progress), 2)

    def _clear_sample_early(
        self, plan, held: HeldObject | None
    ) -> tuple[np.ndarray, Future] | None:
        """Start finding the plan's transfer move's clear sample (:meth:`SourceBinView.
        clear_from`, with the carried object ``held``) on a worker thread, while the arm
        approaches, grasps and lifts: (the move's positions, the future index), or None when
        no prefetch is wanted."""
        if not self._prefetch_wanted():
            return None
        for step in plan.steps:
            if step.name == "transfer" and step.trajectory is not None:
                positions = step.trajectory.positions
                return positions, self._view_pool.submit(self._view.clear_from, positions, held)
        return None

    def _prefetch_once_clear(
        self,
        traj,
        extra: dict,
        held: HeldObject | None,
        early: tuple[np.ndarray, Future] | None = None,
    ):
        """A poll for the transfer move's wait (plan_while_placing): it sends the next plan
        request once the arm has passed the move's first sample from which the planned path,
        with the carried object (``held``), stays out of the source bin's view and the measured
        joints are out of it too. That sample comes from ``early`` (:meth:`_clear_sample_early`)
        when it was found for this very path, else it is found on the first poll, while the
        arm already moves (about 0.1 s for a 70-sample move, more on a busy CPU); a move that
        ends in the view sends nothing (the next plan is then asked for after the place). None
        when no prefetch is wanted."""
        if not self._prefetch_wanted():
            return None
        last = max(len(traj.positions) - 1, 1)
        start: list[int | None] = []  # filled on the first poll that has it

        pending = object()

        def clear_sample():
            """The clear sample (int or None), or ``pending`` while the worker still looks."""
            if early is not None and early[0] is traj.positions:
                if not early[1].done():
                    return pending
                try:
                    return early[1].result()
                except Exception as error:  # the worker failed: find it here instead
                    self.get_logger().warn(f"view check on the worker failed: {error}")
            return self._view.clear_from(traj.positions, held)

        def poll() -> None:
            if not self._prefetch_wanted():
                return
            if not start:
                sample = clear_sample()
                if sample is pending:
                    return
                start.append(sample)
                if start[0] is None:
                    self.get_logger().warn(
                        "the transfer pose leaves the arm in the camera's view of the source "
                        "bin: the next plan is asked for only after the place (check the cell "
                        "layout)",
                        throttle_duration_sec=60.0,
                    )
            if start[0] is None:
                return
            with self._lock:
                js = self._joints
            if js is None:
                return
            i = int(np.argmin(np.abs(traj.positions - js[1]).max(axis=1)))
            if i >= start[0]:
                self._prefetch_if_clear(extra, progress=i / last, held=held)

        return poll

    def _take_prefetch(self) -> PendingPlan | None:
        pending, self._prefetch = self._prefetch, None
        return pending

    def _prefetched_answer(self, pending: PendingPlan):
        """The reply to a request sent ahead; Unavailable when none came within plan_timeout_s
        of sending it (the planner died or restarted) or the run is stopping."""
        left = pending.requested + self.p("plan_timeout_s") - time.monotonic()
        try:
            return self._wait(pending.future, max(left, 0.0), "service plan_grasp (sent ahead)")
        except Unavailable:
            self._plan_client.remove_pending_request(pending.future)
            raise

    def _drop_prefetch(self) -> None:
        """Forget a request sent ahead, after waiting for its answer: the planner answers
        "busy" to a second request while it still works on the first."""
        pending = self._take_prefetch()
        if pending is not None:
            try:
                self._prefetched_answer(pending)
            except Unavailable:
                pass

    def _snapshot(self, round_id: int, after: float) -> str | None:
        folder = self.p("snapshot_dir")
        if not folder:
            return None
        deadline = time.monotonic() + 3.0  # the camera may publish slowly: wait for a frame
        while True:
            with self._lock:
                image = self._image
            if image is not None and image[0] >= after:
                break
            if time.monotonic() > deadline:
                return None
            time.sleep(0.05)
        import cv2

        path = Path(folder) / f"round_{round_id:03d}.png"
        path.parent.mkdir(parents=True, exist_ok=True)
        cv2.imwrite(str(path), cv2.cvtColor(image[1], cv2.COLOR_RGB2BGR))
        return str(path)

    def _round(self, round_id: int, counts) -> PickRecord | None:
        answer = self._plan(0)
        ok, message, cands, scene = answer.success, answer.message, answer.candidates, answer.scene
        timings, gt = answer.timings, answer.ground_truth
        image = self._snapshot(round_id, answer.requested)
        extra = {
            "oracle": self._oracle is not None,
            "plan_message": message,
            "stage_s": answer.stages,
            # sent during the last place (plan_while_placing); the round waited plan_wait_s
            "plan_sent_ahead": answer.prefetched,
            "plan_wait_s": round(answer.wait_s, 4),
            "ground_truth": gt,
            "image": image,
            "counts_before": counts,
        }
        timings = {**timings, "motion": 0.0}
        empty = not ok and message.lower().startswith("no objects")  # "the bin is empty"
        self._empty_answers = self._empty_answers + 1 if empty else 0
        if empty:
            # believed without simulator counts (a real cell) when the next image says so too;
            # with counts, objects are known to be left (else the run ended before this round):
            # one view in which nothing was found is not an empty bin
            if counts is None and self._empty_answers >= 2:
                return None
            return PickRecord(round_id, 0, {}, timings, "no_grasp", message, (), extra)
        if not ok:
            if scene and self._pushes_in_a_row < self.p("max_pushes_in_a_row"):
                loose = answer.unsegmented if self.p("push_avoids_unsegmented") else None
                pushed = self._push(round_id, scene, loose, timings, extra, counts)
                if pushed is not None:
                    self._pushes_in_a_row += 1
                    return pushed
            # no scene: the plan failed before grasping (busy, a timeout, a stage's error), so
            # it is an error, not the planner's answer that no grasp is left
            outcome = "no_grasp" if scene else "error"
            return PickRecord(round_id, 0, {}, timings, outcome, message, tuple(scene), extra)
        self._pushes_in_a_row = 0
        self._streak_pushes = []
        q, _ = self._current()
        plan, skipped, chosen = None, [], None
        extra["offered_grasps"] = offered_grasps(cands)
        order = untried_first([c[0] for c in cands], self._failed_grasps)
        for rank in order:
            T, width, instance, source = cands[rank]
            try:
                plan = plan_pick(
                    T,
                    min(width, grp.GAP_MAX_M),
                    q,
                    self.cell,
                    self.pick_config,
                    place_slot=self._drop_spots.next_slot(),
                )
                chosen = cands[rank]
                extra["chosen_offer"] = rank  # its place in offered_grasps
                break
            except (UnreachableGraspError, ValueError) as error:
                skipped.append(
                    {"instance": instance, "position": T[:3, 3].tolist(), "reason": str(error)}
                )
        extra["skipped_grasps"] = skipped
        if plan is None:
            return PickRecord(
                round_id,
                int(cands[order[0]][2]),
                {},
                timings,
                "skipped",
                f"all {len(cands)} grasps unreachable for the controller",
                tuple(scene),
                extra,
            )
        T, width, instance, source = chosen
        from rgbsq.geometry.transforms import quat_xyzw_from_matrix

        grasp = {
            "position": T[:3, 3].tolist(),
            "quaternion_xyzw": quat_xyzw_from_matrix(T[:3, :3]).tolist(),
            "approach": T[:3, 2].tolist(),
            "width": float(width),
            "flipped": plan.flipped,
            "source": source,
        }
        if gt:  # simulation: name the true object the grasp went for in the pick log
            extra["target_object"] = object_at_grasp(grasp["position"], gt)
        floor_z = float(self.cell.source_bin.T_world_bin[2, 3])
        carried = _held_object(plan.T_world_tcp["grasp"], instance, scene, floor_z)
        outcome, reason, motion = self._execute(plan, extra, counts, carried=carried)
        if outcome == "success":
            height = _dropped_height(instance, scene, floor_z)
            extra["drop_spot"] = self._drop_spots.record(plan.T_world_tcp["place"][:2, 3], height)
            extra["dropped_height_m"] = round(height, 4)
            self._failed_grasps = []
        elif outcome == "failed":
            self._failed_grasps.append(FailedGrasp.from_tcp(T))
        timings["motion"] = motion
        return PickRecord(
            round_id, int(instance), grasp, timings, outcome, reason, tuple(scene), extra
        )

    def _push(
        self,
        round_id: int,
        scene: list[dict],
        unsegmented: np.ndarray | None,
        timings: dict,
        extra: dict,
        counts,
    ):
        """No grasp left: plan a push on the fitted SQs, and the unsegmented bin content when
        given (:mod:`rgbsq.grasping.push`), and run the first reachable one; its PickRecord
        ("pushed"), or None when none can be done."""
        from rgbsq.cell.oracle import source_bin_geometry, visible_cloud
        from rgbsq.cell.push_motion import plan_push_motion
        from rgbsq.grasping import SceneObject
        from rgbsq.grasping.push import fresh_pushes_first, push_candidates, push_summary
        from rgbsq.sq import Superquadric

        camera = np.asarray(self.cell.camera.position, dtype=float)
        objects = []
        for d in scene:
            try:
                sq = Superquadric.from_dict(d)
            except Exception:  # a malformed fit cannot be pushed; the others still can
                continue
            objects.append(SceneObject(int(d["instance_id"]), sq, visible_cloud(sq, camera)))
        t0 = time.perf_counter()
        candidates = fresh_pushes_first(
            push_candidates(objects, source_bin_geometry(self.cell), unsegmented=unsegmented),
            self._streak_pushes,
        )
        q, _ = self._current()
        # why no push ran, in the round's record (a user reading a "no grasp" round asks it)
        unreachable = extra.setdefault("pushes_unreachable", [])
        extra["push_candidates"] = len(candidates)
        for push in candidates:
            try:
                plan = plan_push_motion(push, q, self.cell, self.pick_config)
            except UnreachableGraspError as error:
                unreachable.append({**push_summary(push), "why": str(error)})
                continue
            timings["planning"] = timings.get("planning", 0.0) + time.perf_counter() - t0
            extra["push"] = push_summary(push)
            self._streak_pushes.append(push)
            outcome, reason, motion = self._execute(plan, extra, counts, push=True)
            timings["motion"] = motion
            return PickRecord(
                round_id,
                int(push.instance_id),
                {},
                timings,
                outcome,  # "pushed", or "error" when a server went missing
                reason or f"pushed off {', '.join(push.walls)}",
                tuple(scene),
                extra,
            )
        return None

    def _execute(
        self, plan, extra: dict, counts, push: bool = False, carried: HeldObject | None = None
    ) -> tuple[str, str, float]:
        """Run the steps; (outcome, reason, robot seconds of motion). A push (``push``) only
        reports a failed step in ``reason``; its outcome is always "pushed". ``carried``: the
        object the gripper carries after closing, for the camera-view check of the transfer."""
        motion = 0.0
        held = True
        early = None if push else self._clear_sample_early(plan, carried)
        for step in plan.steps:
            if step.kind == "arm":
                traj = step.trajectory
                try:
                    q_now, _ = self._current(newer_than=time.monotonic())
                    if np.max(np.abs(q_now - traj.positions[0])) > 0.02:
                        # contact (closing on an object) moved the arm: rejoin from where it is
                        traj = plan_move(q_now, traj.positions[-1], self._slow_config)
                    watch = None
                    if step.name == "transfer" and not push:
                        watch = self._prefetch_once_clear(traj, extra, carried, early)
                    ok, why = self._send_trajectory(traj, on_poll=watch)
                    if not ok and "trajectory error -1" in why:
                        # the arm was not where the step starts (e.g. knocked by contact while
                        # settling): rejoin once from the measured joints, slowly
                        q_now, _ = self._current(newer_than=time.monotonic())
                        traj = plan_move(q_now, traj.positions[-1], self._slow_config)
                        self.get_logger().warn(f"{step.name}: {why}; rejoining from the arm")
                        ok, why = self._send_trajectory(traj)
                except Unavailable as error:
                    return "error", f"{step.name}: {error}", motion
                motion += traj.duration
                if not ok:
                    self._gripper_safe(0.0)
                    return ("pushed" if push else "failed"), f"{step.name}: {why}", motion
                if step.name == "transfer" and not push:
                    self._prefetch_if_clear(extra, progress=1.0, held=carried)
                if step.name == "lift":
                    _, knuckle = self._current(newer_than=time.monotonic())
                    held_now, gap = held_after_close(knuckle, self.p("min_held_gap"))
                    extra["gap_after_lift_m"] = gap
                    if not held_now:
                        self._gripper_safe(0.0)
                        return (
                            "failed",
                            f"object slipped during the lift (gap {gap * 1e3:.1f} mm)",
                            motion,
                        )
            else:
                try:
                    ok, knuckle, why = self._gripper_to(step.knuckle)
                except Unavailable as error:
                    return "error", f"{step.name}: {error}", motion
                if not ok:
                    return ("pushed" if push else "failed"), f"{step.name}: {why}", motion
                if step.name == "close":
                    held, gap = held_after_close(knuckle, self.p("min_held_gap"))
                    extra["gap_after_close_m"] = gap
                    if not held:
                        self._gripper_safe(0.0)
                        lift = next(s for s in plan.steps if s.name == "lift")
                        try:
                            self._send_trajectory(lift.trajectory)
                            motion += lift.duration
                        except Unavailable:
                            pass
                        return (
                            "failed",
                            f"nothing held after closing (gap {gap * 1e3:.1f} mm)",
                            motion,
                        )
        if push:
            return "pushed", "", motion
        after = read_until(
            self._counts,
            lambda c: counts is None or c is None or placed(counts[1], c[1]),
            self.p("placement_settle_s"),
        )
        extra["counts_after"] = after
        if counts is None or after is None:
            return ("success" if held else "failed"), "", motion
        if after[1] > counts[1]:
            return "success", "", motion
        reason = f"no new object in the target bin ({counts[1]} -> {after[1]})"
        try:
            lost = outside_both_bins(self._object_states())
        except Unavailable:
            lost = []
        if lost:  # dropped on the way or bounced off: say where it lies
            extra["outside_bins"] = lost
            reason += "; out of both bins: " + ", ".join(
                f"{o['name']} at ({', '.join(f'{v:.2f}' for v in o['position'])}) m" for o in lost
            )
        return "failed", reason, motion

    def _gripper_safe(self, knuckle: float) -> None:
        try:
            self._gripper_to(knuckle)
        except Unavailable:
            pass

    def request_stop(self) -> None:
        """End the run soon: every wait gives up at once (an arm goal in flight is cancelled),
        the run ends with "stopped: shutdown requested" and its summary; see ``finished``."""
        self._stop.set()

    def destroy_node(self) -> None:
        self._stop.set()
        if self._worker is not None:
            self._worker.join(timeout=5.0)
        self._view_pool.shutdown(wait=False, cancel_futures=True)
        self._joint_listener.destroy()
        super().destroy_node()


def _grasped_sq(instance: int, scene: list[dict]) -> dict | None:
    """The plan's scene entry (centre, rotation, scales) of the grasped ``instance``; None when
    the scene has none for it."""
    for sq in scene:
        if int(sq.get("instance_id", -1)) == int(instance) and "scales" in sq:
            return sq
    return None


def _dropped_height(instance: int, scene: list[dict], floor_z: float) -> float:
    """The grasped instance's estimated height once dropped (:func:`dropped_height`); unknown
    SQ: the default."""
    sq = _grasped_sq(instance, scene)
    if sq is not None:
        try:
            return dropped_height(sq["translation"], sq["rotation"], sq["scales"], floor_z)
        except (KeyError, RgbsqError, ValueError):
            pass
    return dropped_height(None, None, None, floor_z)


def _held_object(
    T_world_grasp: np.ndarray, instance: int, scene: list[dict], floor_z: float
) -> HeldObject:
    """The carried object for the view check (:meth:`HeldObject.around`): the grasped
    instance's SQ as the plan's scene gives it (not known when the scene has none), lifted with
    the TCP at ``T_world_grasp`` from the source bin floor at world z ``floor_z`` [m]."""
    sq = _grasped_sq(instance, scene)
    if sq is not None:
        try:
            return HeldObject.around(T_world_grasp, sq["translation"], sq["scales"], floor_z)
        except (KeyError, RgbsqError):
            pass
    return HeldObject.around(T_world_grasp, None, None, floor_z)


def main(args=None) -> int:
    # SIGINT / SIGTERM stop the run first (the arm's goal is cancelled, the summary written)
    # and only then shut ROS down: with rclpy's own handler the context died under the run
    stop = threading.Event()
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    for signum in (signal.SIGINT, signal.SIGTERM):
        signal.signal(signum, lambda *_: stop.set())
    node = None
    code = 0
    try:
        node = CellController()
        executor = MultiThreadedExecutor(num_threads=4)
        executor.add_node(node)
        while rclpy.ok() and not stop.is_set():
            executor.spin_once(timeout_sec=0.1)
            if node.p("exit_when_done") and node.finished.is_set():
                break
        if stop.is_set():
            node.request_stop()
            deadline = time.monotonic() + SHUTDOWN_WAIT_S
            while not node.finished.is_set() and time.monotonic() < deadline:
                executor.spin_once(timeout_sec=0.1)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except (RgbsqError, ParameterException) as error:  # bad parameters or cell layout
        rclpy.logging.get_logger("cell_controller").fatal(f"cannot start: {error}")
        code = 1
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return code


if __name__ == "__main__":
    raise SystemExit(main())
