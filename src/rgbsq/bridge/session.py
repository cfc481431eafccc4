"""A running simulated cell: physics on its own thread, trajectory/gripper execution, camera.

Threads: one physics thread steps PyBullet at ``CellConfig.dt`` and applies the active arm and
gripper references; callers (ROS action/service callbacks) block in :meth:`execute_trajectory` /
:meth:`command_gripper` while polling for completion, cancel and feedback. Every PyBullet call
happens under one lock. While the arm moves, physics runs at ``real_time_factor`` × real time
(0 = as fast as the CPU allows); while idle it runs at real time, which keeps ``/joint_states``
alive without burning the CPU.
"""

from __future__ import annotations

import dataclasses
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from rgbsq.bridge.goals import (
    GOAL_TOLERANCE_VIOLATED,
    PATH_TOLERANCE_VIOLATED,
    SUCCESSFUL,
    TrajectoryGoal,
)
from rgbsq.errors import ConfigError, InvalidInputError
from rgbsq.robot import gripper as grp
from rgbsq.robot import ur5e
from rgbsq.sim.cell import Cell, SceneInfo
from rgbsq.sim.config import CellConfig
from rgbsq.sim.depth_noise import get_noise_model
from rgbsq.sim.objects import ObjectSpec

CANCELED = 1  # not a control_msgs code: the goal was cancelled by the client
_MAX_PACING_SLEEP_S = 0.02  # longest pacing sleep of the physics thread [s]


@dataclass(frozen=True)
class SimSessionConfig:
    """Bridge behaviour (the cell layout itself is ``cell``).

    real_time_factor: physics speed while the arm or gripper moves (0 = as fast as possible).
    depth_noise: ``ideal`` | ``tof`` | ``mono`` (see rgbsq.sim.depth_noise).
    path_tolerance_rad: max |q - q_ref| per joint while moving (the UR driver's JTC uses 0.2).
    goal_tolerance_rad: max |q - q_goal| at the end; goal_time_tolerance_s: extra time allowed.
    gripper_timeout_s: simulated time after which a gripper goal ends unreached.
    settle_max_s: simulated time a new scene may take to come to rest after its last drop
        (``CellConfig.settle_max_steps``, 5 s, is the dataset's cap): a robot cell hands back a
        still pile, since a pile still sliding moves the objects between the first image and
        the first grasp (seen: seed 23, 14 objects, still moving after 7.3 s; at rest after
        9.8 s).
    """

    cell: CellConfig = dataclasses.field(default_factory=CellConfig)
    real_time_factor: float = 0.0
    depth_noise: str = "ideal"
    noise_seed: int = 0
    path_tolerance_rad: float = 0.2
    goal_tolerance_rad: float = 0.01
    goal_time_tolerance_s: float = 1.0
    gripper_timeout_s: float = 3.0
    settle_max_s: float = 30.0

    def __post_init__(self) -> None:
        if not 0.0 <= self.real_time_factor <= 1000.0:
            raise ConfigError(
                f"real_time_factor must be in [0, 1000], got {self.real_time_factor}"
            )
        if self.depth_noise not in ("ideal", "tof", "mono"):
            raise ConfigError(f"depth_noise must be ideal, tof or mono, got {self.depth_noise!r}")
        for name in (
            "path_tolerance_rad",
            "goal_tolerance_rad",
            "goal_time_tolerance_s",
            "gripper_timeout_s",
            "settle_max_s",
        ):
            if not getattr(self, name) > 0:
                raise ConfigError(f"{name} must be > 0, got {getattr(self, name)}")


@dataclass(frozen=True, eq=False)
class CameraFrame:
    """One camera image set. rgb (H, W, 3) uint8; depth (H, W) float32 [m], NaN = no return;
    segmentation (H, W) int32 (0 background, 1..N instances, negative = fixtures); K (3, 3);
    T_world_camera (4, 4) of the optical frame; sim_time [s]."""

    rgb: np.ndarray
    depth: np.ndarray
    segmentation: np.ndarray
    K: np.ndarray
    T_world_camera: np.ndarray
    sim_time: float


@dataclass(frozen=True)
class GripperOutcome:
    """Result of a gripper goal: knuckle angle [rad], gap [m], stalled (blocked by an object),
    reached_goal, cancelled."""

    knuckle_rad: float
    gap_m: float
    stalled: bool
    reached_goal: bool
    cancelled: bool = False


@dataclass
class _ActiveTrajectory:
    goal: TrajectoryGoal
    reference: Callable[[float], tuple[np.ndarray, np.ndarray]]
    start_time: float
    code: int | None = None
    message: str = ""
    desired: np.ndarray | None = None


class SimSession:
    """The cell with its robot, driven from other threads. Use as a context manager."""

    def __init__(self, config: SimSessionConfig | None = None) -> None:
        self.config = config or SimSessionConfig()
        if self.config.cell.robot == "off":
            raise ConfigError("the bridge needs the robot: CellConfig.robot must not be 'off'")
        self.cell = Cell(self.config.cell)
        self.dt = float(self.config.cell.dt)
        self._lock = threading.RLock()
        self._stop = threading.Event()
        self._sim_time = 0.0
        self._active: _ActiveTrajectory | None = None
        self._hold_q = self.cell.robot.joint_positions()
        self._gripper_busy = False
        self._noise_rng = np.random.default_rng(self.config.noise_seed)
        self._noise_model = get_noise_model(self.config.depth_noise)
        self._thread = threading.Thread(target=self._physics_loop, name="physics", daemon=True)
        self._thread.start()

    # ------------------------------------------------------------------------------ physics
    @property
    def sim_time(self) -> float:
        return self._sim_time

    def _physics_loop(self) -> None:
        # Pacing: while idle the physics tracks the wall clock; while the arm or the gripper
        # moves it runs ``real_time_factor`` × real time (0 = free-running). The pacing clock
        # restarts whenever the mode changes, *before* the step, so sim time gained while
        # free-running is never "paid back" by sleeping once the motion ends; a sleep is at
        # most ``_MAX_PACING_SLEEP_S`` so a new goal is noticed promptly.
        wall_start, sim_start = time.monotonic(), self._sim_time
        was_moving: bool | None = None
        while not self._stop.is_set():
            with self._lock:
                moving = self._active is not None or self._gripper_busy
                if moving != was_moving:
                    wall_start, sim_start, was_moving = time.monotonic(), self._sim_time, moving
                self._command_arm()
                self.cell.step(1)
                self._sim_time += self.dt
                self._check_active()
            rtf = self.config.real_time_factor if moving else 1.0
            ahead = 0.0
            if rtf > 0:
                ahead = (self._sim_time - sim_start) / rtf - (time.monotonic() - wall_start)
                if ahead < -0.25:  # fell behind (CPU busy): do not try to catch up
                    wall_start, sim_start = time.monotonic(), self._sim_time
            # sleep(0) still yields: without it a free-running loop re-takes the lock before
            # a waiting caller (cancel, joint states, camera) gets it
            time.sleep(min(ahead, _MAX_PACING_SLEEP_S) if ahead > 0.002 else 0.0)

    def _command_arm(self) -> None:
        robot = self.cell.robot
        if self._active is not None and self._active.code is None:
            t = self._sim_time + self.dt - self._active.start_time
            q_ref, v_ref = self._active.reference(t)
            self._active.desired = np.asarray(q_ref, float)
            robot.command_joint_positions(q_ref, velocities=v_ref)
        else:
            robot.command_joint_positions(self._hold_q)

    def _check_active(self) -> None:
        active = self._active
        if active is None or active.code is not None:
            return
        q = self.cell.robot.joint_positions()
        t = self._sim_time - active.start_time
        error = np.abs(q - active.desired)
        if np.max(error) > self.config.path_tolerance_rad:
            j = int(np.argmax(error))
            self._finish(
                active,
                PATH_TOLERANCE_VIOLATED,
                f"{ur5e.JOINT_NAMES[j]} off its path by {error[j]:.3f} rad at t={t:.2f} s "
                f"(tolerance {self.config.path_tolerance_rad}); blocked by a collision?",
            )
        elif t >= active.goal.duration:
            goal_error = np.max(np.abs(q - active.goal.positions[-1]))
            if goal_error <= self.config.goal_tolerance_rad:
                self._finish(active, SUCCESSFUL, "")
            elif t > active.goal.duration + self.config.goal_time_tolerance_s:
                self._finish(
                    active,
                    GOAL_TOLERANCE_VIOLATED,
                    f"goal missed by {goal_error:.4f} rad after "
                    f"{self.config.goal_time_tolerance_s} s",
                )

    def _finish(self, active: _ActiveTrajectory, code: int, message: str) -> None:
        active.code, active.message = code, message
        self._hold_q = (
            active.goal.positions[-1].copy()
            if code == SUCCESSFUL
            else self.cell.robot.joint_positions()
        )

    # ------------------------------------------------------------------------------ state
    def joint_state(self) -> tuple[list[str], np.ndarray, np.ndarray]:
        """Names (6 arm joints + the gripper knuckle), positions, velocities."""
        with self._lock:
            names, q, qd = self.cell.robot.joint_state_message()
        return list(names), np.asarray(q, float), np.asarray(qd, float)

    def arm_positions(self) -> np.ndarray:
        with self._lock:
            return self.cell.robot.joint_positions()

    # ------------------------------------------------------------------------------ arm
    def execute_trajectory(
        self,
        goal: TrajectoryGoal,
        is_cancelled: Callable[[], bool] = lambda: False,
        on_feedback: Callable[[np.ndarray, np.ndarray], None] | None = None,
        feedback_period_s: float = 0.1,
    ) -> tuple[int, str]:
        """Run ``goal`` to completion; returns (control_msgs error code or CANCELED, message)."""
        with self._lock:
            if self._active is not None:
                return -1, "another trajectory is executing"
            active = _ActiveTrajectory(
                goal, goal.reference(self.cell.robot.joint_positions()), self._sim_time
            )
            active.desired = self.cell.robot.joint_positions()
            self._active = active
            # as on every gripper command (see there): an object asleep in the pads since the
            # last pause must not be left in the air when the arm moves on (in-process, a can
            # stayed at the transfer height, 0.29 m above the target bin, after the place move)
            self.cell.wake_all()
        last_feedback = 0.0
        try:
            while active.code is None:
                if self._stop.is_set():
                    return -1, "bridge shutting down"
                if is_cancelled():
                    with self._lock:
                        self._finish(active, CANCELED, "cancelled")
                    return CANCELED, "cancelled by the client; arm holds where it stopped"
                if (
                    on_feedback is not None
                    and time.monotonic() - last_feedback > feedback_period_s
                ):
                    last_feedback = time.monotonic()
                    with self._lock:
                        desired = active.desired.copy()
                        actual = self.cell.robot.joint_positions()
                    on_feedback(desired, actual)
                time.sleep(0.002)
            return active.code, active.message
        finally:
            with self._lock:
                self._active = None

    # ------------------------------------------------------------------------------ gripper
    def command_gripper(
        self,
        knuckle_rad: float,
        speed_mps: float = grp.SPEED_MAX_MPS,
        force_n: float = 100.0,
        is_cancelled: Callable[[], bool] = lambda: False,
        on_feedback: Callable[[float], None] | None = None,
    ) -> GripperOutcome:
        """Move the fingers to the gap of ``knuckle_rad``; ends reached, stalled on an object,
        cancelled, or after ``gripper_timeout_s`` of simulated time. ``on_feedback(knuckle
        [rad])`` is called about every 50 ms of wall time while the fingers move."""
        if not np.isfinite(knuckle_rad) or not 0.0 <= knuckle_rad <= grp.KNUCKLE_MAX_RAD:
            raise InvalidInputError(
                f"gripper position {knuckle_rad} rad outside [0, {grp.KNUCKLE_MAX_RAD}]"
            )
        with self._lock:
            self.cell.robot.command_gripper(
                knuckle_rad=float(knuckle_rad), speed=speed_mps, force=force_n
            )
            # Waking restarts every object's 2 s sleep timer: an object held still in the pads
            # must not be put to sleep the moment the parting pads leave it alone in its
            # island (graph runs left a can and a pillow at the place height after release;
            # not reproduced in isolation, so this is a guard, not a measured fix)
            self.cell.wake_all()
            self._gripper_busy = True
            start = self._sim_time
        try:
            cancelled = stalled = reached = False
            last_feedback = time.monotonic()
            while True:
                time.sleep(0.002)
                with self._lock:
                    elapsed = self._sim_time - start
                    reached = self.cell.robot.gripper_at_target(tol_m=0.001)
                    stalled = elapsed > 0.1 and self.cell.robot.gripper_stalled()
                    knuckle_now = self.cell.robot.gripper_knuckle()
                if on_feedback is not None and time.monotonic() - last_feedback > 0.05:
                    on_feedback(float(knuckle_now))
                    last_feedback = time.monotonic()
                if reached or stalled or elapsed > self.config.gripper_timeout_s:
                    break
                if is_cancelled() or self._stop.is_set():
                    cancelled = True
                    break
            with self._lock:
                # settle the squeeze a little so a held object is at rest in the pads
                self.cell.step(12)
                self._sim_time += 12 * self.dt
                gap = self.cell.robot.gripper_gap()
                knuckle = self.cell.robot.gripper_knuckle()
            return GripperOutcome(knuckle, gap, bool(stalled), bool(reached), cancelled)
        finally:
            self._gripper_busy = False

    # ------------------------------------------------------------------------------ camera
    def capture(self) -> CameraFrame:
        """Render colour, depth (with the configured noise model) and segmentation now."""
        with self._lock:
            geoms = self.cell.render_geoms()
            sim_time = self._sim_time
        out = self.cell.renderer.render(geoms)
        depth = self._noisy_depth(out)
        camera = self.config.cell.camera
        return CameraFrame(
            out.rgb, depth, out.segmentation, camera.K, camera.T_world_camera, sim_time
        )

    def _noisy_depth(self, out) -> np.ndarray:
        return self._noise_model.apply(out, self._noise_rng)

    # ------------------------------------------------------------------------------ scenes
    def reset_scene(
        self, seed: int, object_set: str | Sequence[ObjectSpec], n_objects: int
    ) -> SceneInfo:
        """Drop a new seeded scene (the arm goes back home, gripper open); ``object_set``: a set
        name or directory, or the specs to draw from. Refused while moving."""
        with self._lock:
            if self._active is not None or self._gripper_busy:
                raise InvalidInputError("cannot reset the scene while the arm or gripper moves")
            scene = self.cell.reset_scene(
                seed=seed,
                object_set=object_set,
                n_objects=n_objects,
                settle_max_steps=round(self.config.settle_max_s * self.config.cell.physics_hz),
            )
            self._hold_q = self.cell.robot.joint_positions()
            return scene

    def object_states(self) -> list[tuple[int, str, np.ndarray, object, bool, bool]]:
        """(id, name, T_world_object, gt SQ in world, in source bin, in target bin) per object."""
        with self._lock:
            sqs = self.cell.gt_superquadrics_world()
            return [
                (
                    i,
                    self.cell.spec(i).name,
                    T,
                    sqs[i],
                    self.cell.in_bin(i, "source"),
                    self.cell.in_bin(i, "target"),
                )
                for i, T in sorted(self.cell.object_poses().items())
            ]

    # ------------------------------------------------------------------------------ life
    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=5.0)
        with self._lock:
            self.cell.close()

    def __enter__(self) -> SimSession:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
