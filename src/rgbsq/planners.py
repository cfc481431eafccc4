"""Names of the grasp planners, importable without loading them (CLI choices, option checks).

``sq``: the SQ planner (:class:`rgbsq.grasping.GraspPlanner`); ``obb``: the same pipeline on
each cloud's bounding box; ``obb_top``: one top-down grasp across that box's footprint;
``centroid``: one top-down grasp at the cloud centroid (:mod:`rgbsq.grasping.baselines`, whose
``planner_class`` maps a name to its class).
"""

PLANNER_KINDS: tuple[str, ...] = ("sq", "obb", "obb_top", "centroid")
