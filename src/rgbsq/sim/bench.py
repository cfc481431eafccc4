"""``rgbsq bench sim`` measurements: physics rate, render time, and the robot's IK/planning.

Wall-clock numbers on a shared machine include time spent waiting for a core, so each result
also has a process-CPU-time version (``*_cpu``) that is robust to other load.
"""

from __future__ import annotations

import os
import time
from typing import Any

import numpy as np


def measure_physics(cell, n_steps: int = 480, repeats: int = 3) -> tuple[float, float]:
    """Median (wall, CPU) physics steps per second of the cell as it is."""
    wall, cpu = [], []
    for _ in range(repeats):
        t0, c0 = time.perf_counter(), time.process_time()
        cell.step(n_steps)
        wall.append(n_steps / (time.perf_counter() - t0))
        cpu.append(n_steps / max(time.process_time() - c0, 1e-9))
    return float(np.median(wall)), float(np.median(cpu))


def measure_render(cell, n_frames: int = 15) -> tuple[float, float]:
    """Median (wall, CPU) milliseconds per rendered frame (colour + depth + segmentation).

    CPU time counts all threads of the process, so with multithreaded ray casting it can
    exceed wall time on an idle machine.
    """
    cell.render()  # warm-up
    wall, cpu = [], []
    for _ in range(n_frames):
        t0, c0 = time.perf_counter(), time.process_time()
        cell.render()
        wall.append(1e3 * (time.perf_counter() - t0))
        cpu.append(1e3 * (time.process_time() - c0))
    return float(np.median(wall)), float(np.median(cpu))


def measure_pick_plan(n_grasps: int = 40, seed: int = 0) -> tuple[float, float]:
    """(median ms of :func:`rgbsq.cell.plan_pick`, median ms of its arm-wall check alone) over
    ``n_grasps`` seeded grasps in the source bin (4 cm up, leaning up to 30 deg), from home."""
    from rgbsq.cell import PickConfig, UnreachableGraspError, plan_pick
    from rgbsq.cell.arm_clearance import bin_walls
    from rgbsq.cell.sequence import arm_wall_contact
    from rgbsq.robot.ur5e import Q_HOME
    from rgbsq.sim.config import CellConfig

    cell, cfg = CellConfig(), PickConfig()
    rng = np.random.default_rng(seed)
    centre = np.asarray(cell.source_bin.T_world_bin)[:3, 3]
    lx, ly, _ = cell.source_bin.inner_size
    walls = bin_walls(cell)
    plan_ms, check_ms = [], []
    for _ in range(n_grasps):
        tilt, azimuth = np.radians(rng.uniform(0, 30)), rng.uniform(0, 2 * np.pi)
        approach = np.array(
            [np.sin(tilt) * np.cos(azimuth), np.sin(tilt) * np.sin(azimuth), -np.cos(tilt)]
        )
        closing = np.cross([np.cos(azimuth + 1.0), np.sin(azimuth + 1.0), 0.0], approach)
        closing /= np.linalg.norm(closing)
        T = np.eye(4)
        T[:3, 0], T[:3, 1], T[:3, 2] = closing, np.cross(approach, closing), approach
        offset = np.array([rng.uniform(-0.35, 0.35) * lx, rng.uniform(-0.35, 0.35) * ly, 0.04])
        T[:3, 3] = centre + offset
        t0 = time.perf_counter()
        try:
            plan = plan_pick(T, 0.05, Q_HOME, cell, cfg)
        except UnreachableGraspError:
            continue
        plan_ms.append(1e3 * (time.perf_counter() - t0))
        t0 = time.perf_counter()
        arm_wall_contact(plan.steps, cell, cfg, walls)
        check_ms.append(1e3 * (time.perf_counter() - t0))
    return float(np.median(plan_ms)), float(np.median(check_ms))


def run_sim_bench(
    n_objects: int = 15,
    seeds: tuple[int, ...] = (0, 1, 2, 3, 4),
    robot: str = "auto",
    solver_iterations: int | None = None,
) -> dict[str, Any]:
    """All ``rgbsq bench sim`` numbers as one JSON-friendly dict.

    Physics is measured right after :meth:`Cell.reset_scene` for each seed (median over
    seeds): a pile that came to rest is asleep then (cheap), one with creeping contacts is not.
    ``*_awake`` repeats the measurement with sleeping disabled (every object simulated).
    solver_iterations: overrides the cell's default (to compare settings).
    """
    from rgbsq.sim.cell import Cell
    from rgbsq.sim.config import CellConfig

    out: dict[str, Any] = {"n_objects": n_objects, "seeds": list(seeds)}
    per_seed = []
    overrides = {} if solver_iterations is None else {"solver_iterations": solver_iterations}
    with Cell(CellConfig(robot=robot, **overrides)) as cell:
        for seed in seeds:
            scene = cell.reset_scene(seed, "builtin", n_objects)
            asleep = measure_physics(cell, 240, 3)
            cell.set_sleeping(False)
            awake = measure_physics(cell, 240, 3)
            cell.set_sleeping(cell.config.sleeping)
            per_seed.append((len(scene.instances), *asleep, *awake))
        out["robot_loaded"] = cell.robot is not None
        arr = np.array(per_seed, float)
        out["objects_in_bin"] = [int(v) for v in arr[:, 0]]
        keys = ("physics_steps_per_s", "physics_steps_per_s_cpu",
                "physics_steps_per_s_awake", "physics_steps_per_s_awake_cpu")  # fmt: skip
        for k, col in zip(keys, arr[:, 1:].T, strict=True):
            out[k] = float(np.median(col))
            out[k + "_per_seed"] = [round(float(v)) for v in col]
            out[k + "_min"] = float(np.min(col))
        H, W = cell.config.camera.height, cell.config.camera.width
        out["render_resolution"] = f"{W}x{H}"
        out["render_ms"], out["render_ms_cpu"] = measure_render(cell)
    try:
        from rgbsq.robot.bench import measure_ik_solves_per_s, measure_trajectory_plan_ms

        out["ik_solves_per_s"] = float(measure_ik_solves_per_s())
        out["trajectory_plan_ms"] = float(measure_trajectory_plan_ms())
        out["pick_plan_ms"], out["pick_arm_check_ms"] = measure_pick_plan()
    except ImportError as exc:
        out["ik_solves_per_s"] = None
        out["trajectory_plan_ms"] = None
        out["pick_plan_ms"] = out["pick_arm_check_ms"] = None
        out["robot_bench_unavailable"] = f"rgbsq.robot.bench not importable: {exc}"
    out["physics_note"] = (
        "median over seeds, measured right after reset_scene with Bullet sleeping enabled "
        "(CellConfig.sleeping); *_awake: sleeping disabled, every object simulated each step"
    )
    out["targets"] = {
        "physics_steps_per_s": ">= 2400 (10x real time at 240 Hz)",
        "physics_steps_per_s_awake_min": ">= 2400 (worst seed, every object simulated)",
        "render_ms": "<= 60",
    }
    out["physics_hz"] = cell.config.physics_hz
    out["solver_iterations"] = cell.config.solver_iterations
    out["load_average_1min"] = os.getloadavg()[0]
    out["cpu_count"] = os.cpu_count()
    return out
