# Parameters of camera_node (ros2 run rgbsq_perception camera_node --ros-args --params-file params/camera_node.yaml)
# Publishes camera/color/image_raw (rgb8) and camera/color/camera_info, sensor-data QoS.
camera_node:
  ros__parameters:
    use_sim_time: false
    # where frames come from: device | video | folder | sim
    #   device  OpenCV capture: location is an index ("0") or a path ("/dev/video2")
    #   video   a video file; folder: the images (png, jpg, bmp, tif) of a folder in name order
    #   sim     relay pybullet_bridge's camera, started with
    #           -r camera/color/image_raw:=sim_camera/color/image_raw
    #           -r camera/color/camera_info:=sim_camera/color/camera_info
    #           (each new sim frame once, sim stamp and intrinsics; the calibration below is unused)
    source: sim
    location: ''
    # video/folder: start again at the end; false = play once
    loop: true
    # when a loop:=false source ends: keep_running (log it, publish nothing more) | exit (code 0)
    on_exhausted: keep_running
    # frames published per second (wall clock; sim: at most this, never a frame twice) [0.1, 120]
    rate_hz: 5.0
    # device: time from exposure to the frame leaving the capture driver, taken off its stamp
    # (planning asks for an image taken after its request); measure yours [0, 1] s
    device_latency_s: 0.05
    # calibration of the raw images [px]; defaults = the simulated camera (640x480, f = 600 px)
    width: 640
    height: 480
    fx: 600.0
    fy: 600.0
    cx: 319.5
    cy: 239.5
    # plumb_bob (5: k1 k2 t1 t2 k3) | rational_polynomial (8) | equidistant (4)
    distortion_model: plumb_bob
    d: [0.0, 0.0, 0.0, 0.0, 0.0]
    frame_id: camera_color_optical_frame
    # a frame of another size than width x height: error (dropped, logged) | resize (to the
    # calibrated size, aspect not kept: the calibration must describe the resized image)
    size_mismatch: error
