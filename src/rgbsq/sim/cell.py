"""The simulated bin-picking cell: PyBullet physics (DIRECT, headless) + ray-cast camera.

Segmentation ids: 0 background (nothing hit), 1..N object instances of the current scene,
``SEG_SOURCE_BIN`` (-1), ``SEG_TARGET_BIN`` (-2), ``SEG_TABLE`` (-3), ``SEG_ROBOT`` (-4).

Determinism: :meth:`Cell.reset_scene` rebuilds the whole PyBullet world (``resetSimulation``)
and then makes the same calls in the same order for the same seed; settling is judged on body
velocities after fixed step chunks, never on wall-clock time, so one seed gives one scene.

Example::

    cell = Cell(CellConfig(robot="off"))
    scene = cell.reset_scene(seed=3, object_set="builtin", n_objects=15)
    frame = cell.render()            # RenderOutput: rgb, depth, segmentation, ...
    sqs = cell.gt_superquadrics_world()
"""

from __future__ import annotations

import logging
import zlib
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from rgbsq.errors import ConfigError, InvalidInputError
from rgbsq.sim import bodies
from rgbsq.sim.config import BinConfig, CameraConfig, CellConfig
from rgbsq.sim.objects import ObjectSet, ObjectSpec, get_object_set
from rgbsq.sim.renderer import RaycastRenderer, RenderGeom, RenderOutput, face_albedo_pattern

log = logging.getLogger(__name__)

#: the bins' physics floors reach this far below their drawn 1 cm floor, into the table top
#: (both static): see bodies.bin_boxes
_SOLID_FLOOR_BELOW_M = 0.04

SEG_SOURCE_BIN, SEG_TARGET_BIN, SEG_TABLE, SEG_ROBOT = -1, -2, -3, -4


@dataclass(frozen=True, eq=False)
class InstanceInfo:
    """One object instance: ``id`` (segmentation value, 1..N), its spec and settled pose."""

    id: int
    spec_name: str
    T_world_object: np.ndarray  # (4, 4)
    body_id: int


@dataclass(frozen=True, eq=False)
class SceneInfo:
    """Result of :meth:`Cell.reset_scene`.

    Attributes:
        seed, object_set: what was asked for.
        n_requested: objects dropped; ``instances`` holds those that came to rest inside the
            source bin (others are removed), renumbered 1..len(instances).
        settle_steps: physics steps run in total (drops + settling).
        settled: whether all objects were still before ``settle_max_steps``.
    """

    seed: int
    object_set: str
    n_requested: int
    instances: tuple[InstanceInfo, ...]
    settle_steps: int
    settled: bool


@dataclass
class _Instance:
    id: int
    spec: ObjectSpec
    body: int
    geom_V: np.ndarray  # float32 (M, 3) object frame
    geom_F: np.ndarray  # uint32
    albedo: np.ndarray


class Cell:
    """Table, source and target bins, optional UR5e + 2F-85, fixed camera above the source bin.

    Args:
        config: the cell layout; ``CellConfig()`` by default.
    """

    def __init__(self, config: CellConfig | None = None) -> None:
        import pybullet as p

        self.p = p
        self.config = config or CellConfig()
        self.client = p.connect(p.DIRECT)
        self.renderer = RaycastRenderer(self.config.camera)
        self.robot = None
        self._instances: dict[int, _Instance] = {}
        self._static_geoms: list[RenderGeom] = []
        self._robot_links: list[tuple[int, np.ndarray, np.ndarray]] = []
        self._build_world()

    # ----------------------------------------------------------------- world
    def _build_world(self) -> None:
        p, c, cfg = self.p, self.client, self.config
        p.resetSimulation(physicsClientId=c)
        p.setPhysicsEngineParameter(
            fixedTimeStep=cfg.dt,
            numSolverIterations=cfg.solver_iterations,
            deterministicOverlappingPairs=1,
            physicsClientId=c,
        )
        p.setGravity(0, 0, -9.81, physicsClientId=c)
        self._instances = {}
        tx, ty, tz = cfg.table_size
        table = [((tx, ty, tz), (cfg.table_centre[0], cfg.table_centre[1], -tz / 2))]
        self.table_body = bodies.spawn_static_boxes(p, c, table, np.eye(4), friction=0.6)
        self.bin_bodies = {}
        geoms = [self._static_geom(table, np.eye(4), SEG_TABLE, (0.55, 0.50, 0.45), 7)]
        for name, bcfg, label in (
            ("source", cfg.source_bin, SEG_SOURCE_BIN),
            ("target", cfg.target_bin, SEG_TARGET_BIN),
        ):
            boxes = bodies.bin_boxes(bcfg)
            solid = bodies.bin_boxes(bcfg, floor_thickness=bcfg.wall + _SOLID_FLOOR_BELOW_M)
            self.bin_bodies[name] = bodies.spawn_static_boxes(p, c, solid, bcfg.T_world_bin)
            geoms.append(self._static_geom(boxes, bcfg.T_world_bin, label, bcfg.color, label))
        self._static_geoms = geoms
        self.renderer.set_static(geoms)
        self._load_robot()

    def _static_geom(self, boxes, T_world_frame, label, color, seed) -> RenderGeom:
        V, F = bodies.boxes_mesh(boxes)
        Vw = V @ T_world_frame[:3, :3].T + T_world_frame[:3, 3]
        alb = np.tile(np.asarray(color, np.float32), (len(F), 1))
        alb *= np.random.default_rng(abs(seed)).uniform(0.93, 1.0, (len(F), 1)).astype(np.float32)
        return RenderGeom(Vw.astype(np.float32), F.astype(np.uint32), label, alb)

    def _load_robot(self) -> None:
        mode = self.config.robot
        self.robot = None
        self._robot_links = []
        if mode == "off":
            return
        try:
            from rgbsq.sim.robot import SimRobot
        except ImportError as exc:
            if mode == "on":
                raise ConfigError(f"robot='on' but rgbsq.sim.robot is unavailable: {exc}") from exc
            log.info("rgbsq.sim.robot not available (%s); cell runs without the arm", exc)
            return
        self.robot = SimRobot(self.client, np.asarray(self.config.T_world_base, float))
        body = getattr(self.robot, "body_id", None)
        if body is None:
            body = getattr(self.robot, "robot_id", None)
        if body is not None:
            self._robot_body = int(body)
            self._robot_links = bodies.body_visual_meshes(self.p, self.client, self._robot_body)

    # ----------------------------------------------------------------- scenes
    def reset_scene(
        self,
        seed: int,
        object_set: str | Sequence[ObjectSpec] = "builtin",
        n_objects: int = 10,
        settle_max_steps: int | None = None,
    ) -> SceneInfo:
        """Rebuild the world and drop ``n_objects`` objects, drawn with replacement from
        ``object_set`` by ``seed``, one by one into the source bin; settle; return the scene.

        settle_max_steps: cap on the settling steps after the last drop (plus 40 per object);
        None = ``config.settle_max_steps``. A pile still moving at the cap is handed back with
        ``settled=False``.
        """
        if n_objects < 0:
            raise InvalidInputError(f"n_objects must be >= 0, got {n_objects}")
        cap = self.config.settle_max_steps if settle_max_steps is None else int(settle_max_steps)
        if cap < 0:
            raise InvalidInputError(f"settle_max_steps must be >= 0, got {cap}")
        objects = get_object_set(object_set)
        if len(objects) == 0:
            raise InvalidInputError(f"object set {objects.name!r} is empty")
        rng = np.random.default_rng(seed)
        self._build_world()
        steps = 0
        for _ in range(n_objects):
            spec = objects[int(rng.integers(len(objects)))]
            self._drop(spec, rng)
            steps += self.step(40)
        settled = False
        while steps < cap + 40 * n_objects:
            steps += self.step(24)
            if self._all_still():
                settled = True
                break
        if self.config.sleeping and settled:
            # Bullet deactivates a body after 2 s below its sleep threshold: run that long
            # (a fixed count, so still deterministic) to hand back a sleeping, cheap pile
            steps += self.step(int(np.ceil(2.1 * self.config.physics_hz)))
        self._remove_escaped()
        return SceneInfo(
            seed=int(seed),
            object_set=objects.name,
            n_requested=n_objects,
            instances=self.instances(),
            settle_steps=steps,
            settled=settled,
        )

    def _drop(self, spec: ObjectSpec, rng: np.random.Generator) -> int:
        b = self.config.source_bin
        R = Rotation.random(random_state=rng).as_matrix()
        radius = 0.5 * float(np.linalg.norm(spec.extents))
        lx, ly, h = b.inner_size
        mx, my = max(lx / 2 - radius, 0.0), max(ly / 2 - radius, 0.0)
        xy = rng.uniform([-mx, -my], [mx, my])
        top = b.T_world_bin[2, 3] + h
        for inst in self._instances.values():
            aabb = self.p.getAABB(inst.body, physicsClientId=self.client)
            top = max(top, aabb[1][2])
        T_bin_obj = np.eye(4)
        T_bin_obj[:3, 3] = [xy[0], xy[1], 0.0]
        T = b.T_world_bin @ T_bin_obj
        T[:3, :3] = R
        # place the object's lowest point (after rotation) 1 cm above the current top
        low = (spec.vertices @ R.T)[:, 2].min()
        T[2, 3] = top + 0.01 - low
        return self.add_object(spec, T)

    def add_object(self, spec: ObjectSpec, T_world_object: np.ndarray) -> int:
        """Spawn one object at a pose; returns its instance id (next free id)."""
        body = bodies.spawn_object(self.p, self.client, spec, T_world_object)
        if self.config.sleeping:
            self.p.changeDynamics(
                body,
                -1,
                activationState=self.p.ACTIVATION_STATE_ENABLE_SLEEPING,
                sleepThreshold=self.config.sleep_threshold,
                physicsClientId=self.client,
            )
        iid = max(self._instances, default=0) + 1
        seed = zlib.crc32(spec.name.encode())
        self._instances[iid] = _Instance(
            id=iid,
            spec=spec,
            body=body,
            geom_V=spec.vertices.astype(np.float32),
            geom_F=spec.faces.astype(np.uint32),
            albedo=_albedo_for(spec, seed),
        )
        return iid

    def set_sleeping(self, enabled: bool) -> None:
        """Allow (True) or forbid (False) resting objects to deactivate; False wakes them."""
        p = self.p
        for inst in self._instances.values():
            state = (
                p.ACTIVATION_STATE_ENABLE_SLEEPING
                if enabled
                else p.ACTIVATION_STATE_DISABLE_SLEEPING
            )
            p.changeDynamics(inst.body, -1, activationState=state, physicsClientId=self.client)
        if not enabled:
            self.wake_all()

    def remove_object(self, instance_id: int) -> None:
        """Delete an instance from the world (ids of the others stay unchanged)."""
        inst = self._instances.pop(instance_id)
        self.p.removeBody(inst.body, physicsClientId=self.client)
        self.wake_all()  # objects resting on the removed one must not stay asleep in the air

    def wake_all(self) -> None:
        """Wake every object (after a teleport or removal that Bullet cannot notice)."""
        for inst in self._instances.values():
            self.p.changeDynamics(inst.body, -1, activationState=self.p.ACTIVATION_STATE_WAKE_UP,
                                  physicsClientId=self.client)  # fmt: skip

    def _all_still(self) -> bool:
        thr = self.config.settle_speed
        for inst in self._instances.values():
            v, w = self.p.getBaseVelocity(inst.body, physicsClientId=self.client)
            if np.linalg.norm(v) > thr or np.linalg.norm(w) > 10 * thr:
                return False
        return True

    def _remove_escaped(self) -> None:
        keep = [i for i in sorted(self._instances) if self.in_bin(i, "source")]
        for i in sorted(set(self._instances) - set(keep)):  # outside the bin: no support
            self.p.removeBody(self._instances.pop(i).body, physicsClientId=self.client)
        renum = {new: self._instances[old] for new, old in enumerate(keep, start=1)}
        for new, inst in renum.items():
            inst.id = new
        self._instances = renum

    # ----------------------------------------------------------------- state
    def step(self, n: int = 1) -> int:
        """Advance physics by ``n`` steps of ``config.dt``; returns ``n``."""
        for _ in range(n):
            self.p.stepSimulation(physicsClientId=self.client)
        return n

    def object_pose(self, instance_id: int) -> np.ndarray:
        """T_world_object (4, 4) of one instance (its spec's object/base frame)."""
        inst = self._instances[instance_id]
        return bodies.base_T_world_link(self.p, self.client, inst.body)

    def object_poses(self) -> dict[int, np.ndarray]:
        """Instance id -> T_world_object (4, 4) for every object in the world."""
        return {i: self.object_pose(i) for i in self._instances}

    def instances(self) -> tuple[InstanceInfo, ...]:
        return tuple(
            InstanceInfo(i, inst.spec.name, self.object_pose(i), inst.body)
            for i, inst in sorted(self._instances.items())
        )

    def spec(self, instance_id: int) -> ObjectSpec:
        return self._instances[instance_id].spec

    def body_id(self, instance_id: int) -> int:
        return self._instances[instance_id].body

    def gt_superquadrics_world(self) -> dict:
        """Instance id -> gt :class:`rgbsq.sq.Superquadric` in the world frame."""
        return {
            i: inst.spec.gt_superquadric.transformed(self.object_pose(i))
            for i, inst in self._instances.items()
        }

    def in_bin(self, instance_id: int, which: str = "source") -> bool:
        """Whether the instance's centre of mass lies inside a bin's inner volume (+2 cm up)."""
        b = self._bin_cfg(which)
        pos, _ = self.p.getBasePositionAndOrientation(
            self._instances[instance_id].body, physicsClientId=self.client
        )
        local = np.linalg.inv(b.T_world_bin) @ np.array([*pos, 1.0])
        lx, ly, h = b.inner_size
        return bool(
            abs(local[0]) <= lx / 2 and abs(local[1]) <= ly / 2 and -0.005 <= local[2] <= h + 0.02
        )

    def _bin_cfg(self, which: str) -> BinConfig:
        if which not in ("source", "target"):
            raise InvalidInputError(f"bin must be 'source' or 'target', got {which!r}")
        return self.config.source_bin if which == "source" else self.config.target_bin

    # ----------------------------------------------------------------- camera
    def render_geoms(self) -> list[RenderGeom]:
        """Posed meshes of what moves (robot, objects); fixtures are pre-rendered."""
        geoms = []
        for link, V, F in self._robot_links:
            T = bodies.link_T_world(self.p, self.client, self._robot_body, link)
            Vw = (V @ T[:3, :3].T + T[:3, 3]).astype(np.float32)
            alb = np.full((len(F), 3), 0.8, np.float32)
            geoms.append(RenderGeom(Vw, F.astype(np.uint32), SEG_ROBOT, alb, "specular"))
        for i, inst in sorted(self._instances.items()):
            T = self.object_pose(i).astype(np.float32)
            Vw = inst.geom_V @ T[:3, :3].T + T[:3, 3]
            geoms.append(RenderGeom(Vw, inst.geom_F, i, inst.albedo, inst.spec.material))
        return geoms

    def render(self) -> RenderOutput:
        """Colour, ideal z-depth and segmentation from the fixed camera (see RenderOutput)."""
        return self.renderer.render(self.render_geoms())

    def render_from(self, camera: CameraConfig) -> RenderOutput:
        """Render from another camera (e.g. a side view); renderers are cached per camera."""
        cache = self.__dict__.setdefault("_extra_renderers", {})
        if camera not in cache:
            cache[camera] = RaycastRenderer(camera)
        r = cache[camera]
        r.set_static(self._static_geoms)
        return r.render(self.render_geoms())

    def close(self) -> None:
        if self.client is not None and self.p.isConnected(self.client):
            self.p.disconnect(self.client)
        self.client = None

    def __enter__(self) -> Cell:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def _albedo_for(spec: ObjectSpec, seed: int) -> np.ndarray:
    return face_albedo_pattern(spec.vertices, spec.faces, spec.color, seed)


__all__ = [
    "SEG_ROBOT",
    "SEG_SOURCE_BIN",
    "SEG_TABLE",
    "SEG_TARGET_BIN",
    "Cell",
    "InstanceInfo",
    "ObjectSet",
    "SceneInfo",
]
