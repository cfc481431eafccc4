"""Frame-delivery figures of ``rgbsq bench camera`` from the stamps each topic carried."""

from __future__ import annotations

import pytest

from rgbsq.graph.camera_bench import frame_delivery


def test_a_frame_counts_as_published_when_any_topic_carried_it():
    d = frame_delivery(
        {
            "color": [0.0, 0.6],
            "color_info": [0.0, 0.2, 0.4, 0.6],
            "depth": [0.0, 0.4, 0.6, 0.6],  # a duplicate counts once
            "depth_info": [0.0, 0.2, 0.4, 0.6, 0.8],
        }
    )
    assert d.published == 5
    assert d.received == {"color": 2, "color_info": 4, "depth": 3, "depth_info": 5}
    assert d.delivered("color") == pytest.approx(0.4)
    assert d.delivered("mask") == 0.0  # a topic that carried nothing
    # perception needs colour and depth of one frame: 0.0 and 0.6
    assert d.complete == 2 and d.gaps_s == pytest.approx((0.6,))


def test_figures_as_json_name_the_longest_wait():
    out = frame_delivery({"color": [1.0, 1.2, 2.0], "depth": [1.0, 1.2, 2.0]}).to_dict()
    assert out["frames_published"] == 3 and out["complete_frames"] == 3
    assert out["delivered_fraction"] == {"color": 1.0, "depth": 1.0}
    assert out["complete_interval_s"]["max"] == pytest.approx(0.8)
    assert out["complete_interval_s"]["mean"] == pytest.approx(0.5)


def test_no_complete_frame_has_no_interval():
    out = frame_delivery({"color": [0.0], "depth": [0.2]}).to_dict()
    assert out["complete_frames"] == 0
    assert out["complete_interval_s"] == {"mean": None, "max": None}
    assert frame_delivery({}).published == 0
