"""Frozen configuration of the simulated bin-picking cell (camera, bins, cell).

World frame: z up (REP-103), metres, origin on the table top directly under the robot base.
Default layout (top view, x forward from the robot, y to its left)::

        y
        ^   target bin centre (0.40, +0.28)
        |
    robot base (0, 0) ----> x
        |
            source bin centre (0.40, -0.28), camera 0.70 m above the table, looking down

Every config loads from a plain dict (``from_dict``) or a YAML file (:meth:`CellConfig.from_yaml`);
unknown keys raise :class:`ConfigError` naming the allowed ones.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from rgbsq.errors import ConfigError


def _check_keys(cls: type, data: Mapping[str, Any]) -> None:
    allowed = {f.name for f in dataclasses.fields(cls)}
    unknown = set(data) - allowed
    if unknown:
        raise ConfigError(
            f"{cls.__name__}: unknown keys {sorted(unknown)}; allowed keys are {sorted(allowed)}"
        )


def _vec3(name: str, value: Any) -> tuple[float, float, float]:
    arr = np.asarray(value, dtype=float)
    if arr.shape != (3,) or not np.all(np.isfinite(arr)):
        raise ConfigError(f"{name} must be 3 finite numbers, got {value!r}")
    return (float(arr[0]), float(arr[1]), float(arr[2]))


@dataclass(frozen=True)
class CameraConfig:
    """Pinhole colour camera, rendered with aligned depth and instance segmentation.

    Defaults: a 640×480 centre crop of the Azure Kinect colour camera's 1280×720 mode.
    That mode has a 90°×59° field of view (Microsoft, "Azure Kinect DK hardware
    specifications"), so the nominal focal length is 640 / tan(45°) = 640 px; rectified
    calibrations of the wide lens come out a little lower, and we use fx = fy = 600 px
    (horizontal FOV of the crop ≈ 56°). See src/rgbsq/sim/README.md.

    Attributes:
        width, height: image size [px].
        fx, fy, cx, cy: intrinsics [px]; cx, cy default to the image centre.
        position: camera optical centre in the world [m].
        look_at: world point the optical axis (+z of the optical frame) passes through [m].
        up_hint: world direction that appears as "up" (−y of the optical frame) in the image.
        near, far: valid depth range [m]; depth outside it is NaN.
    """

    width: int = 640
    height: int = 480
    fx: float = 600.0
    fy: float = 600.0
    cx: float | None = None
    cy: float | None = None
    position: tuple[float, float, float] = (0.40, -0.28, 0.70)
    look_at: tuple[float, float, float] = (0.40, -0.28, 0.0)
    up_hint: tuple[float, float, float] = (0.0, 1.0, 0.0)
    near: float = 0.05
    far: float = 5.0

    def __post_init__(self) -> None:
        if self.width < 8 or self.height < 8:
            raise ConfigError(
                f"camera size must be at least 8×8 px, got {self.width}×{self.height}"
            )
        if self.fx <= 0 or self.fy <= 0:
            raise ConfigError(f"fx, fy must be > 0 px, got {self.fx}, {self.fy}")
        if not 0 < self.near < self.far:
            raise ConfigError(f"need 0 < near < far, got near={self.near}, far={self.far}")
        object.__setattr__(self, "position", _vec3("camera.position", self.position))
        object.__setattr__(self, "look_at", _vec3("camera.look_at", self.look_at))
        object.__setattr__(self, "up_hint", _vec3("camera.up_hint", self.up_hint))
        forward = np.subtract(self.look_at, self.position)
        if np.linalg.norm(forward) < 1e-6:
            raise ConfigError("camera.look_at must differ from camera.position")
        if np.linalg.norm(np.cross(forward, self.up_hint)) < 1e-6 * np.linalg.norm(forward):
            raise ConfigError("camera.up_hint must not be parallel to the viewing direction")

    @property
    def K(self) -> np.ndarray:
        """Intrinsic matrix (3, 3) [px]."""
        cx = (self.width - 1) / 2.0 if self.cx is None else self.cx
        cy = (self.height - 1) / 2.0 if self.cy is None else self.cy
        return np.array([[self.fx, 0.0, cx], [0.0, self.fy, cy], [0.0, 0.0, 1.0]])

    @property
    def T_world_camera(self) -> np.ndarray:
        """Pose (4, 4) of camera_color_optical_frame (x right, y down, z forward) in the world."""
        z = np.subtract(self.look_at, self.position)
        z = z / np.linalg.norm(z)
        x = np.cross(z, self.up_hint)  # right = forward × up (then y = z × x points down)
        x = x / np.linalg.norm(x)
        y = np.cross(z, x)
        T = np.eye(4)
        T[:3, :3] = np.stack([x, y, z], axis=1)
        T[:3, 3] = self.position
        return T

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> CameraConfig:
        _check_keys(cls, data)
        return cls(**dict(data))


@dataclass(frozen=True)
class BinConfig:
    """Open box standing on the table. Inner size and wall thickness [m].

    Defaults (0.40 × 0.30 × 0.15 m inner, 1 cm walls) match a common 40×30 cm tote.
    ``centre`` is the (x, y) of the bin centre on the table [m]; ``yaw`` [rad] about world z.
    """

    centre: tuple[float, float] = (0.40, -0.28)
    inner_size: tuple[float, float, float] = (0.40, 0.30, 0.15)
    wall: float = 0.01
    yaw: float = 0.0
    color: tuple[float, float, float] = (0.20, 0.35, 0.60)

    def __post_init__(self) -> None:
        if len(self.centre) != 2 or len(self.inner_size) != 3:
            raise ConfigError(
                f"bin centre needs 2 numbers and inner_size 3, "
                f"got {self.centre}, {self.inner_size}"
            )
        if min(self.inner_size) <= 0 or self.wall <= 0:
            raise ConfigError(f"bin sizes must be > 0 m, got {self.inner_size}, wall {self.wall}")
        object.__setattr__(self, "centre", tuple(float(v) for v in self.centre))
        object.__setattr__(self, "inner_size", tuple(float(v) for v in self.inner_size))

    @property
    def T_world_bin(self) -> np.ndarray:
        """Pose (4, 4) of the bin frame: centre of the inner floor surface, z up."""
        c, s = np.cos(self.yaw), np.sin(self.yaw)
        T = np.eye(4)
        T[:3, :3] = [[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]
        T[:3, 3] = [self.centre[0], self.centre[1], self.wall]
        return T

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> BinConfig:
        _check_keys(cls, data)
        return cls(**dict(data))


@dataclass(frozen=True)
class CellConfig:
    """Whole cell: physics, layout, camera and robot.

    Attributes:
        physics_hz: physics rate [Hz] (240 is PyBullet's default and what the targets assume).
        table_size: table top (x, y, thickness) [m]; the top surface is world z = 0.
        table_centre: (x, y) of the table centre [m].
        source_bin, target_bin: the two bins.
        camera: the fixed camera above the source bin.
        robot: "auto" loads :class:`rgbsq.sim.robot.SimRobot` when that module is importable,
            "on" requires it, "off" builds the cell without an arm.
        T_world_base: robot base pose (4, 4) as nested lists; identity = base_link at origin.
        solver_iterations: PyBullet constraint-solver iterations per step (PyBullet default 50;
            10 keeps piles and friction grasps stable at about twice the speed of 20;
            see src/rgbsq/sim/README.md, "Physics speed").
        sleeping: let resting objects deactivate (Bullet islands; they wake when something
            touches their island). A settled pile then costs little per step.
        sleep_threshold: PyBullet ``sleepThreshold`` for objects (velocity-like, [m/s]).
        settle_max_steps: cap on settling steps after the last object is dropped.
        settle_speed: an object is still when its linear speed < this [m/s] (and angular < 10×).
    """

    physics_hz: float = 240.0
    table_size: tuple[float, float, float] = (1.4, 1.4, 0.05)
    table_centre: tuple[float, float] = (0.35, 0.0)
    source_bin: BinConfig = field(default_factory=BinConfig)
    target_bin: BinConfig = field(
        default_factory=lambda: BinConfig(centre=(0.40, 0.28), color=(0.55, 0.30, 0.20))
    )
    camera: CameraConfig = field(default_factory=CameraConfig)
    robot: str = "auto"
    T_world_base: tuple[tuple[float, ...], ...] = (
        (1.0, 0.0, 0.0, 0.0),
        (0.0, 1.0, 0.0, 0.0),
        (0.0, 0.0, 1.0, 0.0),
        (0.0, 0.0, 0.0, 1.0),
    )
    solver_iterations: int = 10
    sleeping: bool = True
    sleep_threshold: float = 0.01
    settle_max_steps: int = 1200
    settle_speed: float = 0.005

    def __post_init__(self) -> None:
        if self.physics_hz <= 0:
            raise ConfigError(f"physics_hz must be > 0, got {self.physics_hz}")
        if isinstance(self.robot, bool):  # YAML reads bare on/off as booleans
            object.__setattr__(self, "robot", "on" if self.robot else "off")
        if self.robot not in ("auto", "on", "off"):
            raise ConfigError(f"robot must be 'auto', 'on' or 'off', got {self.robot!r}")
        T = np.asarray(self.T_world_base, dtype=float)
        if T.shape != (4, 4) or not np.allclose(T[3], [0, 0, 0, 1]):
            raise ConfigError(f"T_world_base must be a (4, 4) homogeneous transform, got {T}")
        if not np.allclose(T[:3, :3] @ T[:3, :3].T, np.eye(3), atol=1e-6):
            raise ConfigError("T_world_base rotation is not orthonormal")
        object.__setattr__(self, "T_world_base", tuple(tuple(float(v) for v in r) for r in T))

    @property
    def dt(self) -> float:
        """Physics time step [s]."""
        return 1.0 / self.physics_hz

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> CellConfig:
        """Build from a nested dict (as loaded from YAML); sub-dicts become sub-configs."""
        _check_keys(cls, data)
        kwargs = dict(data)
        for key in ("source_bin", "target_bin"):
            if isinstance(kwargs.get(key), Mapping):
                kwargs[key] = BinConfig.from_dict(kwargs[key])
        if isinstance(kwargs.get("camera"), Mapping):
            kwargs["camera"] = CameraConfig.from_dict(kwargs["camera"])
        return cls(**kwargs)

    @classmethod
    def from_yaml(cls, path: str | Path) -> CellConfig:
        """Load from a YAML file whose top level is a mapping of CellConfig fields."""
        import yaml

        data = yaml.safe_load(Path(path).read_text()) or {}
        if not isinstance(data, Mapping):
            raise ConfigError(f"{path}: expected a mapping at the top level, got {type(data)}")
        return cls.from_dict(data)
