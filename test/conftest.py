"""Shared fixtures. Every ROS process a test starts stays on loopback with its own domain id."""

from __future__ import annotations

import os

import numpy as np
import pytest

from rgbsq.graph.environment import FASTDDS_PROFILE

# DDS must never leave this machine, whatever the caller's environment says.
os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
os.environ.pop("ROS_LOCALHOST_ONLY", None)
# in-process nodes get the same Fast DDS profile as the nodes tests start (whole images)
os.environ.setdefault("FASTRTPS_DEFAULT_PROFILES_FILE", str(FASTDDS_PROFILE))
os.environ.setdefault("OMP_NUM_THREADS", "2")


@pytest.fixture
def rng() -> np.random.Generator:
    """A seeded generator: tests are reproducible."""
    return np.random.default_rng(12345)


@pytest.fixture
def ros_domain():
    """A ROS_DOMAIN_ID reserved for this test, also set in os.environ for in-process rclpy."""
    from rgbsq.graph import reserve_domain_id

    previous = os.environ.get("ROS_DOMAIN_ID")
    with reserve_domain_id() as domain_id:
        os.environ["ROS_DOMAIN_ID"] = str(domain_id)
        yield domain_id
    if previous is None:
        os.environ.pop("ROS_DOMAIN_ID", None)
    else:
        os.environ["ROS_DOMAIN_ID"] = previous


@pytest.fixture
def ros_context(ros_domain):
    """An isolated rclpy context on the reserved domain; shut down after the test."""
    rclpy = pytest.importorskip("rclpy", reason="needs the ROS workspace (make test)")
    context = rclpy.context.Context()
    rclpy.init(context=context, domain_id=ros_domain)
    yield context
    rclpy.try_shutdown(context=context)


@pytest.fixture
def node_graph(ros_domain, tmp_path):
    """A NodeGraph for `ros2 run` processes on the reserved domain; all stopped at teardown."""
    from rgbsq.graph import NodeGraph, loopback_ros_env

    graph = NodeGraph(loopback_ros_env(ros_domain), tmp_path / "logs")
    yield graph
    graph.stop()


@pytest.fixture(scope="session")
def tiny_models(tmp_path_factory):
    """A folder of randomly initialised, tiny SQNet checkpoints (sqnet_full / no_global /
    no_local.pt, seeded): the fitting pipeline end to end in milliseconds, not a useful fit."""
    import torch

    from rgbsq.fitting.network import NetConfig, SQNet

    tiny = NetConfig(
        n_points=64,
        k=8,
        edge_channels=(8, 8, 8, 8),
        global_channels=(8,),
        emb_dim=16,
        mlp=(16,),
        dynamic_graph=False,
    )
    folder = tmp_path_factory.mktemp("tiny_models")
    torch.manual_seed(0)
    for name in ("full", "no_global", "no_local"):
        cfg = NetConfig(
            **{
                **tiny.to_dict(),
                "use_global": name != "no_global",
                "use_local": name != "no_local",
            }
        )
        torch.save(
            {"model": SQNet(cfg).state_dict(), "net_config": cfg.to_dict()},
            folder / f"sqnet_{name}.pt",
        )
    return folder
