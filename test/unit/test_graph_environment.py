"""The environment of every ROS process we start: loopback DDS and our Fast DDS profile."""

from __future__ import annotations

import xml.etree.ElementTree as ET

import pytest

from rgbsq.errors import ConfigError
from rgbsq.graph.environment import FASTDDS_PROFILE, loopback_ros_env

NS = {"f": "http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles"}


def test_loopback_env_confines_dds_and_loads_the_profile():
    env = loopback_ros_env(7, {"AMENT_PREFIX_PATH": "/x", "ROS_LOCALHOST_ONLY": "1"})
    assert env["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "LOCALHOST"
    assert env["ROS_DOMAIN_ID"] == "7" and "ROS_LOCALHOST_ONLY" not in env
    assert env["FASTRTPS_DEFAULT_PROFILES_FILE"] == str(FASTDDS_PROFILE)
    # a profile the user chose is kept
    mine = loopback_ros_env(7, {"AMENT_PREFIX_PATH": "/x", "FASTRTPS_DEFAULT_PROFILES_FILE": "a"})
    assert mine["FASTRTPS_DEFAULT_PROFILES_FILE"] == "a"
    with pytest.raises(ConfigError):
        loopback_ros_env(7, {})
    with pytest.raises(ConfigError):
        loopback_ros_env(300, {"AMENT_PREFIX_PATH": "/x"})


def test_profile_adds_only_a_shared_memory_transport_that_holds_whole_images():
    root = ET.parse(FASTDDS_PROFILE).getroot()
    descriptors = root.findall("f:transport_descriptors/f:transport_descriptor", NS)
    assert [d.findtext("f:type", namespaces=NS) for d in descriptors] == ["SHM"]
    shm = descriptors[0]
    image_bytes = 640 * 480 * 4  # the largest camera image: 32-bit depth (or mask) at 640x480
    assert int(shm.findtext("f:maxMessageSize", namespaces=NS)) > image_bytes
    assert int(shm.findtext("f:segment_size", namespaces=NS)) >= 3 * image_bytes
    participant = root.find("f:participant", NS)
    assert participant.get("is_default_profile") == "true"
    used = participant.findall("f:rtps/f:userTransports/f:transport_id", NS)
    assert [u.text for u in used] == [shm.findtext("f:transport_id", namespaces=NS)]
