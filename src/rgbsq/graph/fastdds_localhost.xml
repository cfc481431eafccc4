<?xml version="1.0" encoding="UTF-8" ?>
<!--
  Fast DDS profile for the processes of one machine (loaded through FASTRTPS_DEFAULT_PROFILES_FILE
  by scripts/env.sh and rgbsq.graph.environment.loopback_ros_env; a value you set yourself wins).

  Why: with ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST, rmw_fastrtps_cpp (Jazzy) gives every process
  a shared-memory transport with Fast DDS's default limits (512 KiB segment, 64 KiB messages).
  A 640x480 image (0.9 MiB rgb8, 1.2 MiB 32FC1) is then cut into ~15-20 fragments, and with the
  sensor-data (best effort) QoS a frame is lost whenever one fragment does not fit the segment in
  time. Measured on the 2-core development machine, bridge alone with 14 objects, 20 s at 5 Hz:
  rgb 41 of 100 frames received, depth 66, a complete colour + depth frame every 0.6 s on average
  (gaps up to 2.6 s), so detect_instances waited 0.4-5.5 s for a fresh image. With this profile:
  100 of 100 of each, gaps 0.21 s. (Asynchronous publishing made it worse: 20 of 100 rgb.)

  What: one more shared-memory transport whose segment holds whole images (4 MiB, messages up to
  4 MiB: no fragments; maxMessageSize may not exceed segment_size, else Fast DDS does not create
  the transport at all). It adds no network transport: discovery and the UDP fallback stay the
  rmw's localhost-only ones. Each process maps one 4 MiB segment in /dev/shm.
-->
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <transport_descriptors>
    <transport_descriptor>
      <transport_id>rgbsq_large_shm</transport_id>
      <type>SHM</type>
      <segment_size>4194304</segment_size>
      <maxMessageSize>4194304</maxMessageSize>
    </transport_descriptor>
  </transport_descriptors>
  <participant profile_name="rgbsq_localhost" is_default_profile="true">
    <rtps>
      <userTransports>
        <transport_id>rgbsq_large_shm</transport_id>
      </userTransports>
      <useBuiltinTransports>false</useBuiltinTransports>
    </rtps>
  </participant>
</profiles>
