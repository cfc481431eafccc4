"""`rgbsq bench sim` output contract (keys read by scripts) on a tiny scene."""

import json
import math

from rgbsq.sim.bench import run_sim_bench


def test_bench_sim_reports_contract_keys_with_measured_values():
    out = run_sim_bench(n_objects=3, seeds=(0,), robot="on")
    json.dumps(out)  # JSON-friendly
    for key in ("physics_steps_per_s", "physics_steps_per_s_awake_min", "render_ms",
                "ik_solves_per_s", "trajectory_plan_ms", "pick_plan_ms",
                "pick_arm_check_ms"):  # fmt: skip
        assert isinstance(out[key], float) and math.isfinite(out[key]) and out[key] > 0, key
    assert out["pick_arm_check_ms"] < out["pick_plan_ms"]  # a part of it
    assert out["robot_loaded"] is True
    assert out["objects_in_bin"] == [3]
    assert out["physics_steps_per_s_per_seed"] == [round(out["physics_steps_per_s"])]
    assert out["solver_iterations"] >= 1 and out["physics_hz"] == 240.0
