"""`rgbsq bench plan --json` output contract, on the cell's fitted scenes and the demo bin."""

from __future__ import annotations

import json
import math

import pytest

from rgbsq.cli import main


@pytest.mark.parametrize("scene", ["demo", "cell"])
def test_bench_plan_reports_contract_keys_with_measured_values(scene, capsys):
    assert (
        main(["bench", "plan", "--json", "--scene", scene, "--scenes", "1", "--repeats", "2"]) == 0
    )
    out = json.loads(capsys.readouterr().out)
    assert out["scene"] == scene and out["repeats"] == 2
    for stage in ("assembly", "scene", "sampling", "quality", "ranking", "collision", "ik"):
        timing = out["stages"][stage]
        assert math.isfinite(timing["median_ms"]) and timing["p95_ms"] >= timing["median_ms"] > 0
    parts = sum(v["median_ms"] for v in out["stages"].values())
    assert out["total_ms"] >= 0.9 * parts  # the total holds the stages (medians of 2 plans)
    assert out["plans_with_grasp"] == 2 and out["median_ranked"] >= 1
    if scene == "cell":  # the first frame of eval pick's first scene (8-15 objects), fitted
        assert len(out["objects"]) == 1 and out["objects"][0] >= 8
