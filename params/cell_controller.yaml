# Parameters of cell_controller (ros2 run rgbsq_grasping cell_controller --ros-args --params-file params/cell_controller.yaml)
# Lengths [m], times [s], angles [rad]. Ranges are declared on the node (ros2 param describe).
cell_controller:
  ros__parameters:
    use_sim_time: false
    # --- run control -------------------------------------------------------------------------
    # start a run as soon as the node is up; otherwise call the ~/start service (std_srvs/Trigger)
    autostart: false
    # shut the node down after the first run (evaluation, demo)
    exit_when_done: false
    # service: call plan_grasp (the real graph); ground_truth: plan on the simulator's true SQs
    # with the planner core in-process (an oracle stand-in, labelled as such in every record)
    planner_mode: service
    # planner core used by ground_truth mode: sq | obb | centroid
    oracle_planner: sq
    # YAML of rgbsq.sim.config.CellConfig (robot base pose, bins); '' = the simulated cell's defaults
    cell_config: ''
    # home joint angles (shoulder_pan .. wrist_3) [rad]; visited at the start and end of a run
    home: [0.0, -1.5707963267948966, 0.0, 0.0, 0.0, 0.0]
    go_home: true
    # ask plan_grasp for the next pick as soon as the carrying arm has left the camera's view of
    # the source bin during the transfer move (its measured joints against the arm's geometry):
    # the next image, fitting and planning then run while the object is carried, lowered and
    # released. The answer is used only after a successful pick; otherwise it is awaited,
    # dropped, and the next round plans anew
    plan_while_placing: true
    # an arm point (URDF shapes, fingers fully open) projected within this many pixels of the
    # source bin's image region counts as hiding it: the request above waits until none does,
    # a fresh request with the arm in view moves home first, and a home in view is refused
    view_margin_px: 25.0
    # after a failed pick, a push or an error the arm is above the source bin and would hide
    # the object it just dropped or pushed: move home before the next image (from low in the
    # bin straight up first); when the arm cannot get out of the view, the run stops
    clear_view_after_failure: true
    # --- simulation / evaluation ---------------------------------------------------------------
    # sim/reset_scene at the start of a run with this seed (-1 = keep the current scene)
    reset_seed: -1
    reset_object_set: builtin
    reset_object_count: 10
    # use sim/get_object_poses: bin-clear test, placement check (target bin count went up)
    check_placement: true
    # after the release, how long the target bin count may take to go up (an object still
    # falling, rolling, or sliding off a finger) before the pick counts as failed [s]
    placement_settle_s: 2.0
    # store the true SQs of the source bin in each pick record (for mRE/mTE/mCD)
    record_ground_truth: true
    # --- logging -------------------------------------------------------------------------------
    # one JSON line per pick plus a summary line is appended here ('' = stdout and ~/picks only)
    log_file: ''
    # save the camera image each grasp was planned from as PNG in this folder ('' = off)
    snapshot_dir: ''
    # --- budget ---------------------------------------------------------------------------------
    # picks the arm may try in one run
    max_attempts: 30
    # planning rounds in one run (attempts + skipped / no-grasp rounds)
    max_rounds: 60
    # stop after this many rounds in a row that placed nothing
    max_consecutive_failures: 6
    # stop after this many planning rounds in a row that found no grasp and could not push.
    # Nothing moved in between: with noise-free depth the answer repeats, but a noisy camera's
    # next image may show a grasp (ToF, ideal: 2 stopped a ToF scene after 3 of 14 picks)
    max_no_grasp_in_a_row: 4
    # when no grasp is left, push an object off a wall / neighbour this often in a row (0 = never);
    # a push may move an object only a few mm (a cup dragged by its rim), so 3 rather than 2
    # (within a streak, a push repeating an earlier one waits behind other objects' pushes)
    max_pushes_in_a_row: 3
    # pushes also keep clear of the unsegmented bin content plan_grasp returns; off: it changed
    # the baselines' push choices and cut a centroid run's clearance (README, Baselines)
    push_avoids_unsegmented: false
    # --- pick geometry ---------------------------------------------------------------------------
    # pre-grasp distance along -approach [m]
    standoff: 0.10
    # least lift along world +z after closing [m]
    lift: 0.15
    # TCP world z (table top = 0) straight above the pre-grasp and at the end of the lift [m]:
    # above the bin walls (0.16 m), so only straight vertical lines run lower near the bin
    safe_height: 0.30
    # TCP height above the target bin floor while carrying / at release [m]
    transfer_height: 0.32
    place_height: 0.20
    # drop spots: a place_columns x place_rows grid spanning place_spread of the target bin's
    # inner length and width; each pick of a run takes the next spot, the one farthest from
    # those used before (1 x 1: always the centre, where placed objects piled up above the rim
    # and were then counted outside both bins)
    place_columns: 3
    place_rows: 3
    place_spread: 0.5
    # extra finger opening over the planner's width before closing [m]
    open_margin: 0.0
    # max joint change allowed between pre-grasp, grasp and lift on one IK branch [rad]
    branch_tol_rad: 1.0
    # on the straight moves near the bins (down, descend, lift, lower, retreat) the forearm and
    # the wrists stay this far from the bin walls, or the grasp counts as unreachable and the
    # next one is taken [m] (the planning scene holds only the gripper and the wrist flange:
    # wrist 1 stopped on the source bin's wall in the descent, rgbsq.cell.arm_clearance)
    arm_wall_margin: 0.005
    # --- motion -----------------------------------------------------------------------------------
    # fraction of the UR5e joint speed / acceleration limits for free moves
    velocity_scale: 0.6
    acceleration_scale: 0.6
    # speed fraction for the straight descend / lift / lower segments
    approach_velocity_scale: 0.2
    # sample step of the trajectories sent to follow_joint_trajectory [s]
    trajectory_dt: 0.02
    # --- gripper -----------------------------------------------------------------------------------
    # closing force [N] (20..235) and per-finger speed [m/s] (0.02..0.15); the simulated pads
    # squeeze with at most about 19 N whatever the force (see rgbsq.sim.robot)
    grip_force: 100.0
    grip_speed: 0.10
    # gap after closing above which something is held [m] (fully closed is ~0)
    min_held_gap: 0.004
    # --- timeouts (the controller never waits forever) -------------------------------------------
    # one plan_grasp answer [s]
    plan_timeout_s: 120.0
    # a sim service answer, and the acceptance of an action goal [s]
    service_timeout_s: 10.0
    # wait for an action result beyond the trajectory duration, and beyond its last feedback
    # (a simulator slowed by a loaded CPU keeps sending feedback; a dead one does not) [s]
    action_margin_s: 10.0
    # one wait_for_service / wait_for_server before a retry [s]
    wait_for_server_s: 2.0
    # end the run when a server stays unavailable this long (planner or bridge died) [s]
    unavailable_timeout_s: 120.0
