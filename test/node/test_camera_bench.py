"""``rgbsq bench camera`` against a real bridge process: whole images reach another process."""

from __future__ import annotations

from pathlib import Path

import pytest

pytest.importorskip("rgbsq_msgs", reason="needs the ROS workspace (make test)")

from rgbsq.graph.camera_bench import run_camera_bench

PARAMS = Path(__file__).resolve().parents[2] / "params" / "pybullet_bridge.yaml"


def test_best_effort_camera_frames_arrive_whole_with_our_profile():
    result = run_camera_bench(PARAMS, duration_s=5.0, rate_hz=4.0, objects=4)
    assert result["options"]["our_profile"]
    assert result["frames_published"] >= 12  # 4 Hz for 5 s, the bridge keeps up
    # without the profile about half of the colour images were lost (see fastdds_localhost.xml)
    for topic in ("color", "depth", "mask"):
        assert result["delivered_fraction"][topic] >= 0.9, result
    assert result["image_bytes"]["color"] > 65_500  # an image larger than one default fragment
    assert result["complete_interval_s"]["max"] < 1.0
