# Parameters of pybullet_bridge
# (ros2 run rgbsq_sim_bridge pybullet_bridge --ros-args --params-file params/pybullet_bridge.yaml)
pybullet_bridge:
  ros__parameters:
    # YAML of rgbsq.sim.config.CellConfig (table, bins, camera, robot base); '' = the defaults
    cell_config: ''
    # physics speed while the arm or gripper moves, x real time (0 = as fast as the CPU allows);
    # motion times are always reported in robot (simulated) seconds
    real_time_factor: 0.0
    # depth noise model of camera/depth/image_raw: ideal | tof | mono (see src/rgbsq/sim/README.md)
    depth_noise: ideal
    noise_seed: 0
    # simulated time a new scene may take to come to rest after its last drop [s]
    settle_max_s: 30.0
    # camera and joint-state publishing rates [Hz, wall clock]
    camera_rate_hz: 5.0
    joint_state_rate_hz: 50.0
    world_frame: world
    camera_frame: camera_color_optical_frame
    # the scene dropped at start-up (sim/reset_scene drops others)
    initial_seed: 0
    initial_object_set: builtin
    initial_object_count: 10
