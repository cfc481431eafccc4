# One parallel-jaw grasp for a Robotiq 2F-85.
# TCP frame: origin midway between the finger pads; +z = approach direction (from the gripper
# towards the object); +x = closing direction of the fingers.

geometry_msgs/PoseStamped tcp_pose
# Finger opening to use before closing [m] (0 .. 0.085).
float64 width
# Unit approach direction in tcp_pose.header.frame_id (equals the TCP +z axis).
geometry_msgs/Vector3 approach
# SQ fit quality of the region the grasp was sampled from, [0, 1]; NaN when the grasp does
# not come from an SQ (the OBB and centroid baselines; the SQ planner's grasps read off the
# measured cloud of an object no SQ grasp serves).
float64 quality
# Top-down score: dot(-approach, world +z); 1 = straight down.
float64 top_down_score
# Distance from the grasp centre to the SQ's centre of mass [m].
float64 distance_to_com
# Instance id of the object to grasp.
uint32 target_instance_id
# Where the grasp comes from: "sq" (sampled on the object's SQ), "cloud" (read off the measured
# cloud of an object no SQ grasp serves), "box" (sampled on the box of that cloud), or the
# baseline planner's name ("obb", "centroid").
string source
