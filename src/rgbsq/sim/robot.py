"""The emulated UR5e + Robotiq 2F-85 in a PyBullet client (the caller owns stepping, 240 Hz).

Grasps hold by contact and friction only: nothing here creates a constraint between the gripper
and an object (the one constraint is the gear coupling the two pad joints, like the real
finger linkage). The arm is position-controlled with the UR5e joint torque limits (150 / 28 N m)
and pi rad/s; each pad is position-controlled with the commanded grip force (20-235 N) as its
force limit and the commanded closing speed (20-150 mm/s) as its velocity limit.

The squeeze on a blocked object is not the commanded force, though. PyBullet's joint motor adds at
most the pad's mass times its target speed per solver iteration, so in the cell (10 solver
iterations, 80 g pads, 100 mm/s) the pads press with about 10 x 0.08 kg x 0.1 m/s / (1/240 s)
= 19 N: measured (a throwaway PyBullet world, not in the repository) 15-16 N on a 24 g box for
commands of 100 and 235 N (20 N for a command of 20 N), and 63 N with 50 iterations. Raising the
motor's target speed while a pad touches something (a throwaway patch) brings the squeeze up to the
command, but light objects then squirt out of the pads: in-process pick runs over seeds 200-210
(``rgbsq eval pick-physics --perception pipeline``) picked 115 of 130 against 117 of 125. So
simulated grasps hold with about the 2F-85's least force (20 N), whatever ``grip_force`` says; a
real cell's grip is firmer.

Pad contact (PyBullet multiplies the two bodies' friction coefficients): lateral 1.0 like
silicone on most rigid objects, torsional ``spinning`` 0.01 m-scale and rolling 1e-4, and a
finite contact stiffness / damping (nominally 1 mm at 100 N; the pads went 0.1-0.3 mm into a
200 g cube but 4-7 mm into a 24 g box, Bullet's contacts being softer on light bodies), which
spreads the normal force over several contact points like a real compliant pad.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from rgbsq.geometry.transforms import quat_xyzw_from_matrix, rotation_from_quat_xyzw
from rgbsq.robot import gripper as grp
from rgbsq.robot import ur5e
from rgbsq.robot.errors import JointLimitError, RobotInputError
from rgbsq.robot.trajectory import JointTrajectory
from rgbsq.robot.urdf import LEFT_PAD_JOINT, RIGHT_PAD_JOINT, write_urdf

SIM_DT = 1.0 / 240.0


@dataclass(frozen=True)
class PadContact:
    """PyBullet dynamics of the two finger links (see module docstring for the choice)."""

    lateral_friction: float = 1.0
    spinning_friction: float = 0.01
    rolling_friction: float = 1e-4
    contact_stiffness: float = 1e5  # [N/m]
    contact_damping: float = 2e3  # [N s/m]


@dataclass(frozen=True)
class ArmGains:
    """PyBullet POSITION_CONTROL gains of the arm joints (tracking at 240 Hz)."""

    position_gain: float = 0.5
    velocity_gain: float = 1.0


@dataclass(frozen=True)
class FollowResult:
    """Tracking of :meth:`SimRobot.follow`: max / final |q - q_ref| [rad] and physics steps."""

    max_error_rad: float
    final_error_rad: float
    steps: int


def _pose(T: npt.ArrayLike) -> tuple[list[float], list[float]]:
    M = np.asarray(T, dtype=float)
    if M.shape != (4, 4) or not np.all(np.isfinite(M)):
        raise RobotInputError(f"expected a finite (4, 4) transform, got {M.shape}")
    return M[:3, 3].tolist(), quat_xyzw_from_matrix(M[:3, :3]).tolist()


class SimRobot:
    """UR5e + 2F-85 loaded into PyBullet client ``client_id`` with ``base_link`` at T_world_base.

    Args:
        client_id: a connected PyBullet client (DIRECT or GUI).
        T_world_base: (4, 4) pose of ``base_link`` in the world [m].
        q_init: (6,) initial joint angles [rad] (default: MoveIt's ``home``).
        pad: friction / stiffness of the pads; gains: arm controller gains.
    """

    joint_names: tuple[str, ...] = ur5e.JOINT_NAMES
    gripper_joint_name: str = grp.KNUCKLE_JOINT_NAME

    def __init__(
        self,
        client_id: int,
        T_world_base: npt.ArrayLike | None = None,
        q_init: npt.ArrayLike | None = None,
        pad: PadContact | None = None,
        gains: ArmGains | None = None,
    ) -> None:
        import pybullet as pb

        self._pb = pb
        self.client_id = int(client_id)
        self.T_world_base = np.eye(4) if T_world_base is None else np.asarray(T_world_base, float)
        pos, quat = _pose(self.T_world_base)
        self.body_id = pb.loadURDF(
            str(write_urdf()),
            basePosition=pos,
            baseOrientation=quat,
            useFixedBase=True,
            flags=pb.URDF_USE_INERTIA_FROM_FILE,
            physicsClientId=self.client_id,
        )
        joints: dict[str, int] = {}
        links: dict[str, int] = {}
        for i in range(pb.getNumJoints(self.body_id, physicsClientId=self.client_id)):
            info = pb.getJointInfo(self.body_id, i, physicsClientId=self.client_id)
            joints[info[1].decode()] = i
            links[info[12].decode()] = i
        self._arm = [joints[n] for n in ur5e.JOINT_NAMES]
        self._pads = [joints[LEFT_PAD_JOINT], joints[RIGHT_PAD_JOINT]]
        self._link = links
        self.gains = gains or ArmGains()
        self.pad = pad or PadContact()
        for j in self._pads:
            pb.changeDynamics(
                self.body_id,
                j,
                lateralFriction=self.pad.lateral_friction,
                spinningFriction=self.pad.spinning_friction,
                rollingFriction=self.pad.rolling_friction,
                contactStiffness=self.pad.contact_stiffness,
                contactDamping=self.pad.contact_damping,
                frictionAnchor=True,
                physicsClientId=self.client_id,
            )
        for j in range(-1, pb.getNumJoints(self.body_id, physicsClientId=self.client_id)):
            pb.changeDynamics(
                self.body_id,
                j,
                linearDamping=0.0,
                angularDamping=0.0,
                physicsClientId=self.client_id,
            )
        # The real 2F-85 couples both fingers through one screw and linkage, so an object is
        # centred between them. Emulated by a gear constraint between the two pad joints (an
        # internal mechanism constraint of the robot body; objects are never constrained).
        self._coupling = pb.createConstraint(
            self.body_id,
            self._pads[0],
            self.body_id,
            self._pads[1],
            pb.JOINT_GEAR,
            [1, 0, 0],
            [0, 0, 0],
            [0, 0, 0],
            physicsClientId=self.client_id,
        )
        pb.changeConstraint(
            self._coupling, gearRatio=-1, erp=0.2, maxForce=500, physicsClientId=self.client_id
        )
        self._grip_target_half = grp.GAP_MAX_M / 2
        self._grip_force = grp.FORCE_MAX_N / 2
        self._grip_speed = grp.SPEED_MAX_MPS
        self.reset_joints(ur5e.Q_HOME if q_init is None else q_init, gap_m=grp.GAP_MAX_M)

    # ----------------------------------------------------------------------------- arm state
    def _check_q(self, q: npt.ArrayLike) -> np.ndarray:
        arr = np.asarray(q, dtype=float)
        if arr.shape != (6,) or not np.all(np.isfinite(arr)):
            raise RobotInputError(f"q must be finite with shape (6,) [rad], got {arr!r}")
        if np.any(arr < ur5e.POSITION_LOWER - 1e-9) or np.any(arr > ur5e.POSITION_UPPER + 1e-9):
            raise JointLimitError(f"q {arr} outside the UR5e limits (+-2 pi, elbow +-pi)")
        return arr

    def joint_positions(self) -> np.ndarray:
        """Arm joint angles (6,) [rad] in :data:`joint_names` order."""
        states = self._pb.getJointStates(self.body_id, self._arm, physicsClientId=self.client_id)
        return np.array([s[0] for s in states])

    def joint_velocities(self) -> np.ndarray:
        """Arm joint velocities (6,) [rad/s]."""
        states = self._pb.getJointStates(self.body_id, self._arm, physicsClientId=self.client_id)
        return np.array([s[1] for s in states])

    def joint_state_message(self) -> tuple[tuple[str, ...], np.ndarray, np.ndarray]:
        """(names (7,), positions (7,), velocities (7,)) for ``/joint_states``: the six arm
        joints then ``robotiq_85_left_knuckle_joint`` [rad] (its velocity by finite slope)."""
        gap, gap_rate = self._gap_and_rate()
        gap = float(np.clip(gap, 0.0, grp.GAP_MAX_M))  # the pads overshoot their limit by µm
        knuckle = float(grp.knuckle_from_gap(gap))
        eps = 1e-4
        slope = (
            float(grp.knuckle_from_gap(min(gap + eps, grp.GAP_MAX_M)))
            - float(grp.knuckle_from_gap(max(gap - eps, 0.0)))
        ) / (2 * eps)
        names = (*self.joint_names, self.gripper_joint_name)
        pos = np.append(self.joint_positions(), knuckle)
        vel = np.append(self.joint_velocities(), slope * gap_rate)
        return names, pos, vel

    def reset_joints(self, q: npt.ArrayLike, gap_m: float | None = None) -> None:
        """Teleport the arm to ``q`` (6,) [rad] (pads to ``gap_m`` [m]) at rest, and hold it."""
        q = self._check_q(q)
        for j, v in zip(self._arm, q, strict=True):
            self._pb.resetJointState(self.body_id, j, v, 0.0, physicsClientId=self.client_id)
        if gap_m is not None:
            half = float(np.clip(gap_m, 0.0, grp.GAP_MAX_M)) / 2
            for j in self._pads:
                self._pb.resetJointState(
                    self.body_id, j, half, 0.0, physicsClientId=self.client_id
                )
            self._grip_target_half = half
        self.command_joint_positions(q)
        self._apply_gripper()

    def command_joint_positions(
        self,
        q: npt.ArrayLike,
        max_vel: float | npt.ArrayLike | None = None,
        velocities: npt.ArrayLike | None = None,
    ) -> None:
        """Set the position targets (6,) [rad] for the next physics steps, with optional
        feed-forward ``velocities`` (6,) [rad/s]; joint speed is capped at ``max_vel`` (default
        pi rad/s) and torque at the UR5e effort limits."""
        q = self._check_q(q)
        vmax = np.broadcast_to(
            ur5e.VELOCITY_MAX if max_vel is None else np.asarray(max_vel, float), (6,)
        )
        if (
            np.any(~np.isfinite(vmax))
            or np.any(vmax <= 0)
            or np.any(vmax > ur5e.VELOCITY_MAX + 1e-9)
        ):
            raise JointLimitError(f"max_vel must be in (0, pi] rad/s, got {vmax}")
        vel = np.zeros(6) if velocities is None else np.asarray(velocities, dtype=float)
        for k, j in enumerate(self._arm):
            self._pb.setJointMotorControl2(
                self.body_id,
                j,
                self._pb.POSITION_CONTROL,
                targetPosition=float(q[k]),
                targetVelocity=float(vel[k]),
                force=float(ur5e.EFFORT_MAX[k]),
                positionGain=self.gains.position_gain,
                velocityGain=self.gains.velocity_gain,
                maxVelocity=float(vmax[k]),
                physicsClientId=self.client_id,
            )

    def follow(
        self,
        trajectory: JointTrajectory,
        step_fn: Callable[[], None],
        sim_dt: float = SIM_DT,
        settle_steps: int = 24,
        on_step: Callable[[float], bool] | None = None,
    ) -> FollowResult:
        """Drive the arm along ``trajectory``: before each call of ``step_fn`` (one physics step
        of ``sim_dt`` [s], owned by the caller) the reference at the end of that step is commanded.
        Then hold the goal for ``settle_steps``. ``on_step(t)`` returning True aborts early."""
        if trajectory.joint_names != self.joint_names:
            raise RobotInputError(
                f"trajectory joints {trajectory.joint_names} != {self.joint_names}"
            )
        n = math.ceil(trajectory.duration / sim_dt - 1e-9)
        max_err, steps = 0.0, 0
        for k in range(1, n + 1 + settle_steps):
            t = min(k * sim_dt, trajectory.duration)
            q_ref, v_ref = trajectory.sample(t)
            self.command_joint_positions(q_ref, velocities=v_ref)
            step_fn()
            steps += 1
            max_err = max(max_err, float(np.max(np.abs(self.joint_positions() - q_ref))))
            if on_step is not None and on_step(k * sim_dt):
                break
        final = float(np.max(np.abs(self.joint_positions() - trajectory.positions[-1])))
        return FollowResult(max_err, final, steps)

    # ------------------------------------------------------------------------------ gripper
    def _apply_gripper(self) -> None:
        for j in self._pads:
            self._pb.setJointMotorControl2(
                self.body_id,
                j,
                self._pb.POSITION_CONTROL,
                targetPosition=self._grip_target_half,
                targetVelocity=0.0,
                force=self._grip_force,
                positionGain=0.5,
                velocityGain=1.0,
                maxVelocity=self._grip_speed,
                physicsClientId=self.client_id,
            )

    def command_gripper(
        self,
        gap_m: float | None = None,
        knuckle_rad: float | None = None,
        speed: float = grp.SPEED_MAX_MPS,
        force: float = 100.0,
    ) -> None:
        """Move the pads to ``gap_m`` [m] (0..0.085) or to the gap of ``knuckle_rad`` [rad]
        (0..0.8), at ``speed`` [m/s] per pad (0.02..0.15) with ``force`` [N] (20..235) per pad.
        To grasp, command a gap smaller than the object: the pads stall on it and squeeze."""
        if (gap_m is None) == (knuckle_rad is None):
            raise RobotInputError("give exactly one of gap_m or knuckle_rad")
        gap = float(grp.gap_from_knuckle(knuckle_rad)) if gap_m is None else grp.check_gap(gap_m)
        self._grip_target_half = gap / 2
        self._grip_speed = grp.check_speed(speed)
        self._grip_force = grp.check_force(force)
        self._apply_gripper()

    def open_gripper(self, speed: float = grp.SPEED_MAX_MPS, force: float = 100.0) -> None:
        """Open fully (85 mm)."""
        self.command_gripper(gap_m=grp.GAP_MAX_M, speed=speed, force=force)

    def _gap_and_rate(self) -> tuple[float, float]:
        states = self._pb.getJointStates(self.body_id, self._pads, physicsClientId=self.client_id)
        return float(states[0][0] + states[1][0]), float(states[0][1] + states[1][1])

    def gripper_gap(self) -> float:
        """Current pad-to-pad gap [m]."""
        return float(np.clip(self._gap_and_rate()[0], 0.0, grp.GAP_MAX_M))

    def gripper_knuckle(self) -> float:
        """Current ``robotiq_85_left_knuckle_joint`` angle [rad] (from the gap)."""
        return float(grp.knuckle_from_gap(self.gripper_gap()))

    def gripper_stalled(self, tol_m: float = 0.001) -> bool:
        """True if the pads stopped short of the commanded gap (blocked, e.g. by an object):
        gap error > ``tol_m`` [m], gap rate < 4 mm/s and both pad motors pushing with at least
        half the commanded force (so it is False right after a new command, before any step)."""
        states = self._pb.getJointStates(self.body_id, self._pads, physicsClientId=self.client_id)
        gap = states[0][0] + states[1][0]
        err = abs(gap - 2 * self._grip_target_half)
        slow = abs(states[0][1] + states[1][1]) < 0.004
        pushing = min(abs(s[3]) for s in states) >= 0.5 * self._grip_force
        return bool(err > tol_m and slow and pushing)

    def gripper_at_target(self, tol_m: float = 0.001) -> bool:
        """True if both pads are within ``tol_m`` [m] of the commanded position."""
        states = self._pb.getJointStates(self.body_id, self._pads, physicsClientId=self.client_id)
        return all(abs(s[0] - self._grip_target_half) <= tol_m for s in states)

    # -------------------------------------------------------------------------------- frames
    def _link_pose(self, name: str) -> np.ndarray:
        s = self._pb.getLinkState(
            self.body_id,
            self._link[name],
            computeForwardKinematics=True,
            physicsClientId=self.client_id,
        )
        T = np.eye(4)
        T[:3, :3] = rotation_from_quat_xyzw(s[5])
        T[:3, 3] = s[4]
        return T

    def T_world_tcp(self) -> np.ndarray:
        """Pose (4, 4) of the TCP (between the pads) in the world, from the simulated links."""
        return self._link_pose("tcp")

    def T_world_tool0(self) -> np.ndarray:
        """Pose (4, 4) of the flange ``tool0`` in the world."""
        return self._link_pose("tool0")

    def finger_link_ids(self) -> tuple[int, int]:
        """PyBullet link indices of the (left, right) finger links, for contact queries."""
        return self._pads[0], self._pads[1]
