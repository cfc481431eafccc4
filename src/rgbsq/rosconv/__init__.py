"""Conversions between ROS messages and the core's numpy types.

This is the only part of :mod:`rgbsq` that touches ROS: it imports message classes
(sensor_msgs, geometry_msgs, rgbsq_msgs), never rclpy, so the nodes stay thin and every conversion
is tested without a running graph. Importing it needs the built workspace on the path.
"""

from rgbsq.rosconv.images import image_to_numpy, numpy_to_image
from rgbsq.rosconv.pointcloud import (
    finite_xyz_or_empty,
    pointcloud2_to_xyz,
    xyz_to_pointcloud2,
)
from rgbsq.rosconv.poses import matrix_to_pose, pose_to_matrix, transform_msg_to_matrix
from rgbsq.rosconv.superquadrics import msg_to_superquadric, superquadric_to_msg
from rgbsq.rosconv.time import stamp_to_seconds

__all__ = [
    "finite_xyz_or_empty",
    "image_to_numpy",
    "matrix_to_pose",
    "msg_to_superquadric",
    "numpy_to_image",
    "pointcloud2_to_xyz",
    "pose_to_matrix",
    "stamp_to_seconds",
    "superquadric_to_msg",
    "transform_msg_to_matrix",
    "xyz_to_pointcloud2",
]
