# Parameters of depth_mask_node
# (ros2 run rgbsq_perception depth_mask_node --ros-args --params-file params/depth_mask_node.yaml)
depth_mask_node:
  ros__parameters:
    # sensor: an aligned depth topic (RGB-D camera, or the simulator with any noise model)
    # depth_anything: a metric Depth Anything V2 model from depth_weights_dir (practical on a CPU)
    # depth_pro: Apple's Depth Pro from depth_weights_dir (minutes per image on 2 cores: use a GPU)
    depth_backend: sensor
    # fit the depth to the known bin (floor, walls, rim) and the table around it in every image,
    # removing a monocular estimate's scale / shift / smooth warp (mono: median error over the
    # objects 20 mm -> about 1 mm); auto: bin for depth_anything and depth_pro, none for sensor
    # bin | none | auto (a refused fit is a warning and keeps the unaligned depth)
    depth_alignment: auto
    # geometric: our weight-free RGB-D segmentation (default); sam2: SAM 2 from sam2_weights_dir;
    # ground_truth: the simulator's segmentation topic (tests and ablations only)
    mask_backend: geometric
    # local weight folders (never downloaded at run time), e.g. made on a machine with internet by
    #   huggingface-cli download apple/DepthPro-hf --local-dir /models/depth_pro
    depth_weights_dir: ''
    sam2_weights_dir: ''
    # what SAM 2 segments: depth (the paper's depth-based segmentation) | rgb
    sam2_image: depth
    device: cpu
    # YAML of the cell layout (camera pose in the world, source bin); '' = simulated defaults
    cell_config: ''
    world_frame: world
    min_points: 50
    # colour / depth / ground-truth images are matched when their stamps differ by less [s]
    sync_tolerance_s: 0.02
    # detect_instances waits this long for a fresh image when the request says 0 [s]
    default_timeout_s: 10.0
    # true: process every incoming frame and publish (costs CPU); false: only on detect_instances
    stream: false
    publish_overlay: true
