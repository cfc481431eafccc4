"""pybullet_bridge: a simulated UR5e + Robotiq 2F-85 cell with the real drivers' interfaces.

Publishes   /joint_states (sensor_msgs/JointState, 6 arm joints + robotiq_85_left_knuckle_joint)
            camera/color/image_raw (rgb8), camera/color/camera_info,
            camera/depth/image_raw (32FC1 [m], aligned to colour, with the depth noise model),
            camera/depth/camera_info                         (all sensor-data QoS)
            sim/ground_truth/instance_mask (32SC1; debug/evaluation only)
Actions     scaled_joint_trajectory_controller/follow_joint_trajectory (FollowJointTrajectory)
            robotiq_gripper_controller/gripper_cmd (ParallelGripperCommand)
Services    sim/reset_scene (ResetScene), sim/get_object_poses (GetObjectPoses; evaluation only)

Physics is headless (PyBullet DIRECT) and runs on its own thread; see rgbsq.bridge.SimSession.
"""

from __future__ import annotations

import threading
import time

import rclpy
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rclpy.action import ActionServer, CancelResponse, GoalResponse
from rclpy.callback_groups import MutuallyExclusiveCallbackGroup, ReentrantCallbackGroup
from rclpy.executors import ExternalShutdownException, MultiThreadedExecutor
from rclpy.node import Node
from rclpy.qos import qos_profile_sensor_data
from sensor_msgs.msg import CameraInfo, Image, JointState
from std_msgs.msg import Header
from trajectory_msgs.msg import JointTrajectoryPoint

from rgbsq.bridge import GoalRejected, SimSession, SimSessionConfig, validate_trajectory_goal
from rgbsq.bridge.goals import INVALID_GOAL
from rgbsq.bridge.session import CANCELED
from rgbsq.robot import gripper as grp
from rgbsq.rosconv import matrix_to_pose, numpy_to_image, superquadric_to_msg
from rgbsq.sim.config import CellConfig
from rgbsq_msgs.action import FollowJointTrajectory, ParallelGripperCommand
from rgbsq_msgs.srv import GetObjectPoses, ResetScene
from rgbsq_sim_bridge.periodic import PeriodicThread


def _float_range(low: float, high: float) -> list[FloatingPointRange]:
    return [FloatingPointRange(from_value=low, to_value=high, step=0.0)]


def _camera_info(header: Header, K, width: int, height: int) -> CameraInfo:
    info = CameraInfo(header=header, width=width, height=height, distortion_model="plumb_bob")
    info.d = [0.0] * 5
    info.k = [float(v) for v in K.reshape(-1)]
    info.r = [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]
    info.p = [
        float(K[0, 0]),
        0.0,
        float(K[0, 2]),
        0.0,
        0.0,
        float(K[1, 1]),
        float(K[1, 2]),
        0.0,
        0.0,
        0.0,
        1.0,
        0.0,
    ]
    return info


class PyBulletBridge(Node):
    """Thin ROS layer over :class:`rgbsq.bridge.SimSession`."""

    def __init__(self, **kwargs) -> None:
        super().__init__("pybullet_bridge", **kwargs)
        d = ParameterDescriptor
        self.declare_parameter(
            "cell_config",
            "",
            d(description="YAML of rgbsq.sim.config.CellConfig ('' = defaults)", read_only=True),
        )
        self.declare_parameter(
            "real_time_factor",
            0.0,
            d(
                description="physics speed while moving, x real time (0 = as fast as possible)",
                floating_point_range=_float_range(0.0, 1000.0),
                read_only=True,
            ),
        )
        self.declare_parameter(
            "depth_noise",
            "ideal",
            d(description="depth noise model: ideal | tof | mono", read_only=True),
        )
        self.declare_parameter(
            "noise_seed", 0, d(description="seed of the depth noise", read_only=True)
        )
        self.declare_parameter(
            "settle_max_s",
            30.0,
            d(
                description="simulated time a new scene may take to come to rest [s]",
                floating_point_range=_float_range(0.1, 600.0),
                read_only=True,
            ),
        )
        self.declare_parameter(
            "camera_rate_hz",
            5.0,
            d(
                description="camera frames per second (wall clock)",
                floating_point_range=_float_range(0.1, 60.0),
                read_only=True,
            ),
        )
        self.declare_parameter(
            "joint_state_rate_hz",
            50.0,
            d(
                description="/joint_states rate (wall clock)",
                floating_point_range=_float_range(1.0, 500.0),
                read_only=True,
            ),
        )
        self.declare_parameter(
            "world_frame", "world", d(description="world frame id", read_only=True)
        )
        self.declare_parameter(
            "camera_frame",
            "camera_color_optical_frame",
            d(
                description="optical frame id of the colour and aligned depth images",
                read_only=True,
            ),
        )
        self.declare_parameter("initial_seed", 0, d(description="seed of the first scene"))
        self.declare_parameter(
            "initial_object_set",
            "builtin",
            d(description="object set of the first scene: builtin | random_urdfs | a directory"),
        )
        self.declare_parameter(
            "initial_object_count",
            10,
            d(
                description="objects in the first scene (0 = empty bin)",
                integer_range=[IntegerRange(from_value=0, to_value=40, step=1)],
            ),
        )

        p = self.get_parameter
        cell_path = p("cell_config").value
        cell = CellConfig.from_yaml(cell_path) if cell_path else CellConfig()
        self.session = SimSession(
            SimSessionConfig(
                cell=cell,
                real_time_factor=p("real_time_factor").value,
                depth_noise=p("depth_noise").value,
                noise_seed=p("noise_seed").value,
                settle_max_s=p("settle_max_s").value,
            )
        )
        self.world_frame = p("world_frame").value
        self.camera_frame = p("camera_frame").value
        self._motion_lock = threading.Lock()
        self._gripper_lock = threading.Lock()
        scene = self.session.reset_scene(
            p("initial_seed").value, p("initial_object_set").value, p("initial_object_count").value
        )
        self.get_logger().info(f"scene seed={scene.seed}: {len(scene.instances)} objects")

        actions = ReentrantCallbackGroup()
        services = MutuallyExclusiveCallbackGroup()
        qos = qos_profile_sensor_data
        self._rgb_pub = self.create_publisher(Image, "camera/color/image_raw", qos)
        self._rgb_info_pub = self.create_publisher(CameraInfo, "camera/color/camera_info", qos)
        self._depth_pub = self.create_publisher(Image, "camera/depth/image_raw", qos)
        self._depth_info_pub = self.create_publisher(CameraInfo, "camera/depth/camera_info", qos)
        self._seg_pub = self.create_publisher(Image, "sim/ground_truth/instance_mask", qos)
        self._joint_pub = self.create_publisher(JointState, "/joint_states", 10)
        # threads, not executor timers: see periodic.py for what the timers cost the physics
        self._streams = [
            PeriodicThread(
                "camera", 1.0 / p("camera_rate_hz").value, self._survive(self._publish_camera)
            ),
            PeriodicThread(
                "joint_states",
                1.0 / p("joint_state_rate_hz").value,
                self._survive(self._publish_joint_states),
            ),
        ]
        self._trajectory_server = ActionServer(
            self,
            FollowJointTrajectory,
            "scaled_joint_trajectory_controller/follow_joint_trajectory",
            execute_callback=self._execute_trajectory,
            goal_callback=self._accept_trajectory,
            cancel_callback=lambda _: CancelResponse.ACCEPT,
            callback_group=actions,
        )
        self._gripper_server = ActionServer(
            self,
            ParallelGripperCommand,
            "robotiq_gripper_controller/gripper_cmd",
            execute_callback=self._execute_gripper,
            goal_callback=self._accept_gripper,
            cancel_callback=lambda _: CancelResponse.ACCEPT,
            callback_group=actions,
        )
        self.create_service(
            ResetScene, "sim/reset_scene", self._reset_scene, callback_group=services
        )
        self.create_service(
            GetObjectPoses, "sim/get_object_poses", self._object_poses, callback_group=services
        )
        self.get_logger().info("ready")

    # -- sensors -------------------------------------------------------------------------------
    def _survive(self, publish):
        """``publish`` for a stream's thread: a failure is logged and the stream goes on; once
        ROS is shut down (Ctrl-C before destroy_node stops the streams) it is silent."""

        def tick() -> None:
            try:
                publish()
            except Exception as error:
                if self.context.ok():
                    self.get_logger().error(
                        f"{publish.__name__} failed: {error}", throttle_duration_sec=5.0
                    )

        return tick

    def _header(self, frame: str) -> Header:
        return Header(stamp=self.get_clock().now().to_msg(), frame_id=frame)

    def _publish_camera(self) -> None:
        # Stamped before the capture, which snapshots the scene first: the render then takes
        # 40 ms alone and up to 0.45 s beside physics and fitting, while the arm moves on. A
        # stamp taken after it passed an image of the arm over the bin off as taken after a
        # plan request sent once the arm had left the view.
        header = self._header(self.camera_frame)
        try:
            frame = self.session.capture()
        except Exception as error:  # never let a render failure kill the bridge
            self.get_logger().error(f"camera render failed: {error}", throttle_duration_sec=5.0)
            return
        height, width = frame.depth.shape
        info = _camera_info(header, frame.K, width, height)
        self._rgb_pub.publish(numpy_to_image(frame.rgb, "rgb8", header))
        self._depth_pub.publish(numpy_to_image(frame.depth.astype("float32"), "32FC1", header))
        self._seg_pub.publish(numpy_to_image(frame.segmentation.astype("int32"), "32SC1", header))
        self._rgb_info_pub.publish(info)
        self._depth_info_pub.publish(info)

    def _publish_joint_states(self) -> None:
        names, q, qd = self.session.joint_state()
        msg = JointState(header=self._header(""), name=names)
        msg.position = [float(v) for v in q]
        msg.velocity = [float(v) for v in qd]
        self._joint_pub.publish(msg)

    # -- trajectory action ---------------------------------------------------------------------
    def _accept_trajectory(self, goal_request) -> GoalResponse:
        if self._motion_lock.locked():
            self.get_logger().warn("trajectory rejected: another trajectory is executing")
            return GoalResponse.REJECT
        return GoalResponse.ACCEPT

    def _execute_trajectory(self, goal_handle):
        result = FollowJointTrajectory.Result()
        if not self._motion_lock.acquire(blocking=False):
            goal_handle.abort()
            result.error_code, result.error_string = (
                INVALID_GOAL,
                "another trajectory is executing",
            )
            return result
        try:
            trajectory = goal_handle.request.trajectory
            points = trajectory.points
            try:
                goal = validate_trajectory_goal(
                    trajectory.joint_names,
                    [pt.time_from_start.sec + 1e-9 * pt.time_from_start.nanosec for pt in points],
                    [list(pt.positions) for pt in points],
                    [list(pt.velocities) for pt in points],
                    self.session.arm_positions(),
                )
            except GoalRejected as rejection:
                self.get_logger().warn(f"trajectory rejected: {rejection}")
                goal_handle.abort()
                result.error_code, result.error_string = rejection.code, str(rejection)
                return result
            names = list(self.session.cell.robot.joint_names)

            def feedback(desired, actual):
                fb = FollowJointTrajectory.Feedback(header=self._header(""), joint_names=names)
                fb.desired = JointTrajectoryPoint(positions=[float(v) for v in desired])
                fb.actual = JointTrajectoryPoint(positions=[float(v) for v in actual])
                fb.error = JointTrajectoryPoint(
                    positions=[float(a - b) for a, b in zip(actual, desired, strict=True)]
                )
                goal_handle.publish_feedback(fb)

            started = time.monotonic()
            code, message = self.session.execute_trajectory(
                goal, is_cancelled=lambda: goal_handle.is_cancel_requested, on_feedback=feedback
            )
            self._report_speed(goal.duration, time.monotonic() - started)
            if code == CANCELED:
                goal_handle.canceled()
                result.error_code, result.error_string = 0, message
            elif code == 0:
                goal_handle.succeed()
                result.error_code = 0
            else:
                goal_handle.abort()
                result.error_code, result.error_string = code, message
            return result
        finally:
            self._motion_lock.release()

    def _report_speed(self, robot_s: float, wall_s: float) -> None:
        """Log how fast a trajectory ran against the robot time it asked for [s]; warn when it
        ran more than 1 s behind the ``real_time_factor`` (real time when 0 = as fast as
        possible): a shared CPU or a contact-heavy step, and a client that waits the
        trajectory's duration plus a margin may give up on it."""
        factor = robot_s / wall_s if wall_s > 0 else float("inf")
        text = f"trajectory of {robot_s:.2f} s ran in {wall_s:.2f} s ({factor:.2f}x real time)"
        wanted = self.session.config.real_time_factor or 1.0
        if wall_s > robot_s / wanted + 1.0:
            self.get_logger().warn(f"{text}: the physics ran slower than {wanted:g}x real time")
        else:
            self.get_logger().debug(text)

    # -- gripper action ------------------------------------------------------------------------
    def _accept_gripper(self, goal_request) -> GoalResponse:
        command = goal_request.command
        if list(command.name) not in ([], [grp.KNUCKLE_JOINT_NAME]) or len(command.position) != 1:
            self.get_logger().warn(
                f"gripper goal rejected: needs one position for {grp.KNUCKLE_JOINT_NAME}, "
                f"got names={list(command.name)} positions={list(command.position)}"
            )
            return GoalResponse.REJECT
        position = command.position[0]
        if not 0.0 <= position <= grp.KNUCKLE_MAX_RAD:  # NaN fails too
            self.get_logger().warn(
                f"gripper goal rejected: position {position} rad outside "
                f"[0, {grp.KNUCKLE_MAX_RAD}]"
            )
            return GoalResponse.REJECT
        if self._gripper_lock.locked():
            self.get_logger().warn("gripper goal rejected: gripper busy")
            return GoalResponse.REJECT
        return GoalResponse.ACCEPT

    def _execute_gripper(self, goal_handle):
        command = goal_handle.request.command
        speed = command.velocity[0] if len(command.velocity) else grp.SPEED_MAX_MPS
        force = command.effort[0] if len(command.effort) else 100.0
        result = ParallelGripperCommand.Result()

        def feedback(knuckle: float) -> None:
            state = JointState(
                header=self._header(""), name=[grp.KNUCKLE_JOINT_NAME], position=[knuckle]
            )
            goal_handle.publish_feedback(ParallelGripperCommand.Feedback(state=state))

        with self._gripper_lock:
            try:
                outcome = self.session.command_gripper(
                    command.position[0],
                    speed_mps=min(max(speed, grp.SPEED_MIN_MPS), grp.SPEED_MAX_MPS),
                    force_n=min(max(force, grp.FORCE_MIN_N), grp.FORCE_MAX_N),
                    is_cancelled=lambda: goal_handle.is_cancel_requested,
                    on_feedback=feedback,
                )
            except Exception as error:
                self.get_logger().error(f"gripper command failed: {error}")
                goal_handle.abort()
                return result
        result.state = JointState(
            header=self._header(""), name=[grp.KNUCKLE_JOINT_NAME], position=[outcome.knuckle_rad]
        )
        result.stalled, result.reached_goal = outcome.stalled, outcome.reached_goal
        if outcome.cancelled:
            goal_handle.canceled()
        else:
            goal_handle.succeed()
        return result

    # -- services ------------------------------------------------------------------------------
    def _reset_scene(self, request, response):
        try:
            scene = self.session.reset_scene(
                int(request.seed), request.object_set or "builtin", int(request.object_count)
            )
        except Exception as error:
            response.success, response.message = False, f"reset failed: {error}"
            return response
        response.success = True
        state = "at rest" if scene.settled else "still moving at the settle cap"
        response.message = f"{len(scene.instances)} objects, {state} (seed {scene.seed})"
        response.instance_ids = [int(i.id) for i in scene.instances]
        response.object_names = [i.spec_name for i in scene.instances]
        return response

    def _object_poses(self, request, response):
        header = self._header(self.world_frame)
        try:
            states = self.session.object_states()
        except Exception as error:
            response.success, response.message = False, f"failed: {error}"
            return response
        response.header = header
        for instance_id, name, T, gt_sq, in_source, in_target in states:
            response.instance_ids.append(int(instance_id))
            response.object_names.append(name)
            response.poses.append(matrix_to_pose(T))
            response.ground_truth.append(superquadric_to_msg(gt_sq, instance_id, header, 1.0))
            response.in_source_bin.append(bool(in_source))
            response.in_target_bin.append(bool(in_target))
        response.success, response.message = True, f"{len(states)} objects"
        return response

    def destroy_node(self) -> None:
        for stream in self._streams:
            stream.stop()
        self.session.close()
        super().destroy_node()


def main(args=None) -> None:
    rclpy.init(args=args)
    node = None
    try:
        node = PyBulletBridge()
        executor = MultiThreadedExecutor(num_threads=4)
        executor.add_node(node)
        executor.spin()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()


if __name__ == "__main__":
    main()
