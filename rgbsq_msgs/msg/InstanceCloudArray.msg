# All instance clouds of one image. header.frame_id is the camera optical frame.
std_msgs/Header header
InstanceCloud[] instances
# Camera pose in the world (bin) frame: header.frame_id = world frame, child_frame_id = camera
# optical frame; maps camera coordinates to world coordinates.
geometry_msgs/TransformStamped world_from_camera
# Bin content in no instance: measured points inside the bin that no instance cloud carries
# (pieces the masks dropped as too small, objects a mask backend missed), depth-noise specks
# removed (rgbsq.perception.unsegmented). Points x, y, z float32 [m] in header.frame_id; the
# grasp planner keeps the gripper off them. Empty when the node knows no bin.
sensor_msgs/PointCloud2 unsegmented
