# Parameters of sq_fitting_node (ros2 run rgbsq_fitting sq_fitting_node --ros-args --params-file params/sq_fitting_node.yaml)
sq_fitting_node:
  ros__parameters:
    # full | no_pre | no_post | no_global | no_local | optim_only (see README, "Fitting")
    method: full
    # folder of the sqnet_*.pt checkpoints; '' = the committed models in src/rgbsq/models/
    checkpoint_dir: ''
    # instances with fewer observed points are reported, not fitted
    min_points: 50
    # instances whose cloud extent exceeds this are reported, not fitted [m]
    max_extent_m: 0.6
    # instances refined at once (threads); 1 refines one after the other. On the 2-core
    # development machine: rgbsq bench fit 101.2 ms per instance with 2, 143.5 with 1
    # (rgbsq bench fit --json --refine-workers N)
    refine_workers: 2
    # the network's second look: it also predicts from each cloud turned by this angle about
    # the viewing ray, and the refinement screens both guesses [deg]; 0 = one look. 90 lowers
    # the eval fit means but made the cell's refinement 1.3x (ideal) to 1.6x (tof) slower per
    # round for no gain in picks (src/rgbsq/models/MODEL_CARD.md, "Second look")
    second_look_deg: 0.0
    # YAML of the cell layout (as the grasp planner's); '' = the simulated cell's defaults.
    # Its source bin floor is the plane the floor term keeps the SQs out of
    cell_config: ''
    # weight of the refinement's floor term (rgbsq.fitting.optim_fitter; eval fit uses 2);
    # 0 ignores the floor. Off in the cell: the planner's support step trims SQs to the floor
    # anyway, and with 2 the picks did not get better (graph runs within one run's spread,
    # in process under tof 7 failed picks against none; README, "Floor term")
    floor_weight: 0.0
    # statistical outlier removal before the network: a point goes when its mean distance to
    # its 20 nearest neighbours exceeds the cloud's mean by this many standard deviations.
    # 2 for a monocular depth estimate (Depth Pro: the one-RGB-camera cell), whose silhouettes
    # are smeared: eval pick under mono depth 82/85 picks, SQs 10.0 / 5.08 / 69.9 deg / mm /
    # mm^2, against 81/85 and 13.6 / 10.44 / 264.6 at 5. For a depth sensor (ToF, stereo) set
    # 5: under tof 149/159 picks in two runs against 224/249 in three at 2, better SQ means too;
    # eval fit's clouds use 5 (eval pick sets 5 for its ideal and tof depth; MODEL_CARD.md,
    # "Outlier removal")
    outlier_std_ratio: 2.0
    # hand back an earlier request's fit of an instance whose view is unchanged: its footprint
    # and the depths in and around it (its SQ's silhouette grown by 4 cells of 4 mrad) as they
    # were when it was fitted (src/rgbsq/fitting/reuse.py); false fits every instance each time
    reuse_unchanged_fits: true
    # the view may differ by this much in depth, cell by cell, one cell of slack for edge
    # pixels [m]; 1 mm sensor noise agrees on 98 % of the cells, a 5 mm lift on 52 %
    reuse_depth_tol_m: 0.004
    # one fit serves at most this many later requests before the object is fitted again
    reuse_max_reuses: 10
    publish_markers: true
    # fit every InstanceCloudArray arriving on instance_clouds (streaming use); the cell's
    # graph asks through the fit_superquadrics service instead (results are published either way)
    subscribe_clouds: false
    # a fit_superquadrics request waits this long for a fit already running, then fails [s]
    busy_wait_s: 5.0
