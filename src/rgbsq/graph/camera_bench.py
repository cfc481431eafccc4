"""``rgbsq bench camera``: how many of the bridge's camera frames reach another process whole.

The bridge runs as its own process (``ros2 run``, the evaluation's environment); a subscriber in
this process listens with sensor-data QoS (best effort) to the five camera topics for a while.
Every frame the bridge publishes carries one stamp on all five topics, so a frame counts as
published when any topic carried its stamp (the two small camera_info topics nearly always do)
and as delivered on a topic when that topic carried it. Perception needs a colour and a depth
image of one frame; the gaps between such complete frames are what a PlanGrasp request waits
for at worst. Without a Fast DDS profile that gives shared memory room for a whole image
(``--no-profile``), large images go as 64 KiB fragments and best effort drops a frame when one
fragment is lost (see ``fastdds_localhost.xml``).
"""

from __future__ import annotations

import dataclasses
import itertools
import os
import tempfile
import threading
import time
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np

#: (short name, topic, "image" | "info"), as pybullet_bridge publishes them
CAMERA_TOPICS: tuple[tuple[str, str, str], ...] = (
    ("color", "camera/color/image_raw", "image"),
    ("color_info", "camera/color/camera_info", "info"),
    ("depth", "camera/depth/image_raw", "image"),
    ("depth_info", "camera/depth/camera_info", "info"),
    ("mask", "sim/ground_truth/instance_mask", "image"),
)


@dataclasses.dataclass(frozen=True)
class FrameDelivery:
    """What arrived of the frames published in one listening window.

    published: frames (distinct stamps) any topic carried; received: per topic, how many of
    those it carried; complete: frames with both a colour and a depth image; gaps_s: time
    between consecutive complete frames by stamp [s] (empty with fewer than two).
    """

    published: int
    received: Mapping[str, int]
    complete: int
    gaps_s: tuple[float, ...]

    def delivered(self, topic: str) -> float:
        """Fraction of the published frames ``topic`` carried (0 when none was published)."""
        return self.received.get(topic, 0) / self.published if self.published else 0.0

    def to_dict(self) -> dict:
        gaps = np.asarray(self.gaps_s, dtype=float)
        return {
            "frames_published": self.published,
            "frames_received": dict(self.received),
            "delivered_fraction": {k: round(self.delivered(k), 4) for k in self.received},
            "complete_frames": self.complete,
            "complete_interval_s": {
                "mean": float(gaps.mean()) if gaps.size else None,
                "max": float(gaps.max()) if gaps.size else None,
            },
        }


def frame_delivery(stamps_by_topic: Mapping[str, Sequence[float]]) -> FrameDelivery:
    """Delivery figures from the stamps [s] each topic carried (duplicates ignored).

    >>> d = frame_delivery({"color": [0.0, 0.4], "depth": [0.0, 0.2, 0.4], "color_info": [0.2]})
    >>> d.published, d.received["color"], d.complete, d.gaps_s
    (3, 2, 2, (0.4,))
    """
    sets = {k: set(v) for k, v in stamps_by_topic.items()}
    frames = set().union(*sets.values()) if sets else set()
    complete = sorted(sets.get("color", set()) & sets.get("depth", set()))
    gaps = tuple(float(b - a) for a, b in itertools.pairwise(complete))
    return FrameDelivery(
        published=len(frames),
        received={k: len(v & frames) for k, v in sets.items()},
        complete=len(complete),
        gaps_s=gaps,
    )


def _stamp_s(msg) -> float:
    return msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec


def listen(context, duration_s: float, first_frame_timeout_s: float, grace_s: float = 1.0):
    """Subscribe to :data:`CAMERA_TOPICS` on ``context``; wait for the first frame, then keep
    the stamps of the frames first seen in the next ``duration_s`` (their late parts may
    arrive up to ``grace_s`` after). Returns ({short name: [stamp s]}, image sizes {name:
    bytes})."""
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node
    from rclpy.qos import qos_profile_sensor_data
    from sensor_msgs.msg import CameraInfo, Image

    node = Node("camera_bench_listener", context=context)
    lock = threading.Lock()
    seen: dict[str, list[float]] = {name: [] for name, _, _ in CAMERA_TOPICS}
    sizes: dict[str, int] = {}
    first_seen: dict[float, float] = {}  # stamp -> monotonic time it was first seen
    started = threading.Event()

    def on_message(name: str, kind: str):
        def callback(msg) -> None:
            stamp = _stamp_s(msg)
            with lock:
                seen[name].append(stamp)
                first_seen.setdefault(stamp, time.monotonic())
                if kind == "image":
                    sizes[name] = len(msg.data)
            started.set()

        return callback

    for name, topic, kind in CAMERA_TOPICS:
        msg_type = Image if kind == "image" else CameraInfo
        node.create_subscription(msg_type, topic, on_message(name, kind), qos_profile_sensor_data)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    stop = threading.Event()

    def spin() -> None:
        while not stop.is_set() and context.ok():
            executor.spin_once(timeout_sec=0.05)

    thread = threading.Thread(target=spin, name="camera_bench_spin", daemon=True)
    thread.start()
    try:
        if not started.wait(first_frame_timeout_s):
            raise TimeoutError(f"no camera message within {first_frame_timeout_s:.0f} s")
        window_start = time.monotonic()
        time.sleep(duration_s)
        window_end = time.monotonic()
        time.sleep(grace_s)
    finally:
        stop.set()
        thread.join(timeout=5.0)
        executor.shutdown()
        node.destroy_node()
    with lock:
        kept = {s for s, t in first_seen.items() if window_start <= t < window_end}
        return {k: [s for s in v if s in kept] for k, v in seen.items()}, dict(sizes)


def run_camera_bench(
    params_file: Path,
    duration_s: float = 20.0,
    rate_hz: float = 5.0,
    objects: int = 14,
    seed: int = 0,
    use_profile: bool = True,
) -> dict:
    """Start pybullet_bridge (``objects`` in the bin, camera at ``rate_hz``), listen for
    ``duration_s`` and return the figures of :class:`FrameDelivery` plus the settings.
    ``use_profile=False`` leaves out our Fast DDS profile (rmw_fastrtps's own defaults)."""
    import rclpy

    from rgbsq.graph import NodeGraph, NodeSpec, loopback_ros_env, reserve_domain_id
    from rgbsq.graph.environment import FASTDDS_PROFILE

    with reserve_domain_id() as domain, tempfile.TemporaryDirectory() as logs:
        env = loopback_ros_env(domain)
        if not use_profile:
            env.pop("FASTRTPS_DEFAULT_PROFILES_FILE", None)
        saved = {k: os.environ.get(k) for k in env}
        dropped = {k: os.environ[k] for k in list(os.environ) if k not in env}
        os.environ.update(env)  # this process's rclpy reads them when its context starts
        for k in dropped:
            del os.environ[k]
        context = rclpy.context.Context()
        graph = NodeGraph(env, Path(logs))
        try:
            graph.start(
                NodeSpec(
                    "rgbsq_sim_bridge",
                    "pybullet_bridge",
                    str(params_file),
                    {
                        "initial_object_count": int(objects),
                        "initial_seed": int(seed),
                        "camera_rate_hz": float(rate_hz),
                    },
                )
            )
            rclpy.init(context=context, domain_id=domain)
            stamps, sizes = listen(context, duration_s, first_frame_timeout_s=120.0)
            graph.check_alive()
        finally:
            rclpy.try_shutdown(context=context)
            graph.stop()
            for k, v in saved.items():
                if v is None:
                    os.environ.pop(k, None)
                else:
                    os.environ[k] = v
            os.environ.update(dropped)
    result = frame_delivery(stamps).to_dict()
    result["image_bytes"] = sizes
    result["options"] = {
        "duration_s": duration_s,
        "camera_rate_hz": rate_hz,
        "objects": objects,
        "seed": seed,
        "fastdds_profile": env.get("FASTRTPS_DEFAULT_PROFILES_FILE"),
        "our_profile": env.get("FASTRTPS_DEFAULT_PROFILES_FILE") == str(FASTDDS_PROFILE),
    }
    return result
