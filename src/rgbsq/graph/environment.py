"""The environment every ROS process we start gets: loopback-only DDS and its own domain id."""

from __future__ import annotations

import contextlib
import os
from collections.abc import Iterator, Mapping
from pathlib import Path

from rgbsq.errors import ConfigError

#: Fast DDS profile of our processes: a shared-memory transport that carries whole images
FASTDDS_PROFILE = Path(__file__).resolve().parent / "fastdds_localhost.xml"


def loopback_ros_env(domain_id: int, base: Mapping[str, str] | None = None) -> dict[str, str]:
    """A copy of ``base`` (default: os.environ) with DDS confined to this machine.

    Sets ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` (Jazzy's replacement for
    ROS_LOCALHOST_ONLY), the given ``ROS_DOMAIN_ID`` and rmw_fastrtps_cpp, and (unless already
    set) ``FASTRTPS_DEFAULT_PROFILES_FILE`` to :data:`FASTDDS_PROFILE`, which lets camera images
    through shared memory whole (see the file for why and the measured loss without it). It
    refuses to run when ``AMENT_PREFIX_PATH`` is unset, since then no package can be found.
    """
    if not 0 <= domain_id <= 232:
        raise ConfigError(f"ROS_DOMAIN_ID must be in 0..232, got {domain_id}")
    env = dict(os.environ if base is None else base)
    if not env.get("AMENT_PREFIX_PATH"):
        raise ConfigError(
            "AMENT_PREFIX_PATH is not set: run `make test`/`make demo` or `. scripts/env.sh` first"
        )
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    env.pop("ROS_LOCALHOST_ONLY", None)
    env["ROS_DOMAIN_ID"] = str(domain_id)
    env.setdefault("RMW_IMPLEMENTATION", "rmw_fastrtps_cpp")
    env.setdefault("FASTRTPS_DEFAULT_PROFILES_FILE", str(FASTDDS_PROFILE))
    env["PYTHONUNBUFFERED"] = "1"
    return env


@contextlib.contextmanager
def reserve_domain_id() -> Iterator[int]:
    """A ROS_DOMAIN_ID (1..100) no other process of ours holds, for the duration of the block.

    Uses ros-jazzy-domain-coordinator, which reserves an id by binding a local TCP port.
    """
    from domain_coordinator import domain_id

    with domain_id() as reserved:
        yield int(reserved)
