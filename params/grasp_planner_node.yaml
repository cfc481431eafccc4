# Parameters of grasp_planner_node
# (ros2 run rgbsq_grasping grasp_planner_node --ros-args --params-file params/grasp_planner_node.yaml)
grasp_planner_node:
  ros__parameters:
    # sq: superquadric grasps (the method); baselines through the same checks: obb (the same
    # sampling on each cloud's bounding box), obb_top / centroid (one top-down grasp per object)
    planner: sq
    # YAML of the cell layout (robot base pose, source bin); '' = the simulated cell's defaults
    cell_config: ''
    world_frame: world
    # quality gate of the paper: a grasp is kept when both contact regions have mean C > sigma,
    # with C_i = exp(-d_i / quality_scale_m) for SQ surface samples vs the observed cloud
    sigma: 0.5
    quality_scale_m: 0.005
    # instances whose measured depth points are fewer than this share of their mask pixels
    # (transparent or shiny objects: ToF returns 10-16 % of a glass bottle) are planning-scene
    # obstacles, not grasp targets
    min_depth_coverage: 0.3
    # complete each SQ whose axis is near vertical down to the bin floor or the object under it,
    # through space the camera cannot see (seen from above, an upright can is a floating disc),
    # and trim an SQ that sinks more than 4 mm into the floor back to it (its top kept)
    rest_on_support: true
    # an instance whose points lie mostly inside a larger instance's SQ is a part of that object
    # (the masks cut a U-channel or a mug along a crease): its points join the larger one
    join_parts: true
    # keep the gripper off the bin content in no instance (pieces the masks dropped as too
    # small, such as the wall tops of a U-channel standing open side up; objects a mask backend
    # missed): the detection's unsegmented points are planning-scene obstacles
    unsegmented_obstacles: true
    # pre-grasp standoff along -approach and lift height, both collision-checked [m]
    standoff_m: 0.10
    lift_m: 0.10
    # max angle between the approach direction and straight down [deg]
    max_tilt_deg: 60.0
    # collision model: padding on the gripper boxes and voxel size of the observed clouds [m]
    # (see rgbsq.grasping.config.GraspPlannerConfig for why 2 mm / 5 mm)
    gripper_padding_m: 0.002
    voxel_size_m: 0.005
    # the fingers open to the SQ width + 10 mm, and wider (up to the 85 mm stroke) where the
    # target's measured cloud needs it for each finger to come down this far beside it [m]
    # (a fit narrower than the object put a finger on a U-channel's wall); 0 = no widening
    finger_clearance_m: 0.004
    # objects left with no valid SQ grasp get straight-down grasps read off their measured
    # cloud (rgbsq.grasping.cloud_grasps), ranked after every SQ grasp, where their SQ stands
    # at most cloud_fallback_max_top_m above the bin floor: an upright U-channel is fitted as
    # the plate of its inner floor, which no SQ grasp can hold. Taller SQs with no grasp are
    # round or blocked objects, where cloud grasps failed under ToF noise (see the README)
    cloud_fallback: true
    cloud_fallback_max_top_m: 0.02
    # objects still left with no valid grasp get the SQ sampler's grasps on the box of their
    # measured cloud (rgbsq.grasping.cloud_box, what the obb baseline plans on), without the
    # quality gate, ranked after every other grasp (source "box"; see the README)
    box_fallback: true
    # an SQ that leaves more than unexplained_share of its object's cloud farther than
    # unexplained_distance_m outside it does not describe the object (an L-bracket lying on
    # its side fitted as the plate of one arm): the object gets the box fallback's grasps
    # instead of SQ grasps (rgbsq.grasping.quality_gate.unexplained_share); 1.0 = never, the
    # default (with 0.30 a mask holding two objects lost both their grasps; see the README)
    unexplained_share: 1.0
    unexplained_distance_m: 0.010
    # grasps whose closing axis turns more than square_tol_deg off the faces at its contacts
    # (SQ grasps: the SQ's normals; cloud grasps: the footprint's sides) rank after the square
    # ones of their top-down tie group: a pad closing at an angle onto a flat face holds it by
    # one edge (U-channels closed 11-15 degrees off their faces slipped in the lift); 0 = off
    square_tol_deg: 5.0
    # grasps on a cloud's box (the box fallback; the obb baseline plans only on these) taller
    # than 4 cm keep their grasp line at or below this fraction of the box's half height above
    # its centre: the box gives a ball, a lying bottle or a cup vertical sides they do not have
    # near the top, and pads at 0.7 held only their top ~12 mm (README, "Box grasps near the top")
    box_max_line_height: 0.4
    max_alternatives: 10
    # timeouts of the chained service calls [s]
    perception_timeout_s: 30.0
    fitting_timeout_s: 30.0
    # '' = the fitting node's own method parameter
    fitting_method: ''
