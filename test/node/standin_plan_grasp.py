"""A stand-in plan_grasp server for the cell controller's node tests (run with python).

The real grasp_planner_node needs the perception nodes (detect_instances), which do not exist
yet; this serves PlanGrasp from the simulator's true SQs (sim/get_object_poses) with the planner
core (rgbsq.cell.oracle). With ``-p unreachable_first:=true`` it puts an unreachable grasp
(1.5 m beyond the robot) first, so the controller must skip it; with ``-p no_grasps:=true`` it
answers "nothing reachable" (with the scene, whether the arm was at home when asked and the
request's ``refit``), so the controller must fall back to pushing;
with ``-p sees_nothing:=true`` it answers "no objects detected" although objects are left.
A grasp's reply says how many objects were in the target bin and in neither bin (carried) when
the request came.
"""

from __future__ import annotations

import threading
import time

import numpy as np
import rclpy
from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.executors import ExternalShutdownException, MultiThreadedExecutor
from rclpy.node import Node
from sensor_msgs.msg import JointState

from rgbsq.cell.oracle import make_planner, plan_on_ground_truth
from rgbsq.robot import ur5e
from rgbsq.rosconv import matrix_to_pose, msg_to_superquadric, superquadric_to_msg
from rgbsq.sim.config import CellConfig
from rgbsq_msgs.msg import GraspCandidate, StageTiming
from rgbsq_msgs.srv import GetObjectPoses, PlanGrasp

UNREACHABLE_XYZ = (1.5, -1.5, 0.05)


class StandIn(Node):
    def __init__(self) -> None:
        super().__init__("standin_plan_grasp")
        self.declare_parameter("unreachable_first", False)
        self.declare_parameter("no_grasps", False)
        self.declare_parameter("sees_nothing", False)
        self.cell = CellConfig()
        self.planner = make_planner("sq")
        group = ReentrantCallbackGroup()
        self.poses = self.create_client(
            GetObjectPoses, "sim/get_object_poses", callback_group=group
        )
        self.q = None
        self.create_subscription(JointState, "/joint_states", self._js, 10, callback_group=group)
        self.create_service(PlanGrasp, "plan_grasp", self._plan, callback_group=group)
        self.get_logger().info("stand-in plan_grasp ready")

    def _js(self, msg: JointState) -> None:
        names = list(msg.name)
        if all(n in names for n in ur5e.JOINT_NAMES):
            self.q = np.array([msg.position[names.index(n)] for n in ur5e.JOINT_NAMES])

    def _candidate(self, T, width, instance, header):
        g = GraspCandidate(width=float(width), target_instance_id=int(instance), source="sq")
        g.tcp_pose.header = header
        g.tcp_pose.pose = matrix_to_pose(T)
        g.approach.x, g.approach.y, g.approach.z = (float(v) for v in T[:3, 2])
        return g

    def _plan(self, request, response):
        t0 = time.perf_counter()
        if not self.poses.wait_for_service(timeout_sec=2.0):
            response.success, response.message = False, "sim/get_object_poses unavailable"
            return response
        done = threading.Event()
        future = self.poses.call_async(GetObjectPoses.Request())
        future.add_done_callback(lambda _: done.set())
        if not done.wait(10.0):
            response.success, response.message = False, "get_object_poses timed out"
            return response
        poses = future.result()
        gt = {
            int(i): msg_to_superquadric(m)
            for i, m, s in zip(
                poses.instance_ids, poses.ground_truth, poses.in_source_bin, strict=True
            )
            if s
        }
        header = poses.header
        response.scene.header = header
        response.scene.superquadrics = [
            superquadric_to_msg(sq, i, header, 1.0) for i, sq in gt.items()
        ]
        if not gt or self.get_parameter("sees_nothing").value:
            response.success, response.message = False, "no objects detected"
            return response
        result = plan_on_ground_truth(
            gt, self.cell, self.q, self.planner, request.target_instance_id
        )
        grasps = [
            self._candidate(c.T_world_tcp, c.width, c.instance_id, header) for c in result.ranked
        ]
        if self.get_parameter("unreachable_first").value and grasps:
            T = np.diag([1.0, -1.0, -1.0, 1.0])
            T[:3, 3] = UNREACHABLE_XYZ
            grasps.insert(0, self._candidate(T, 0.04, grasps[0].target_instance_id, header))
        response.timings = [StageTiming(stage="planning", seconds=time.perf_counter() - t0)]
        if not grasps or self.get_parameter("no_grasps").value:
            at_home = self.q is not None and np.max(np.abs(self.q - ur5e.Q_HOME)) < 0.01
            response.success = False
            response.message = (
                f"nothing reachable (arm {'at' if at_home else 'away from'} home, "
                f"refit {request.refit})"
            )
            return response
        # what the cell held when the request came (an object in neither bin is being carried)
        carried = sum(
            not src and not tgt
            for src, tgt in zip(poses.in_source_bin, poses.in_target_bin, strict=True)
        )
        response.success = True
        response.message = (
            f"stand-in: ground-truth SQs (target bin {sum(poses.in_target_bin)}, "
            f"in neither bin {carried})"
        )
        response.grasp, response.alternatives = grasps[0], grasps[1:]
        return response


def main() -> None:
    rclpy.init()
    node = None
    try:
        node = StandIn()
        executor = MultiThreadedExecutor(num_threads=3)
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
