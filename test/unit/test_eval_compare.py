"""Paired comparison of pick evaluations (`rgbsq eval compare`)."""

import json

import numpy as np
import pytest

from rgbsq.cli import main
from rgbsq.evaluation.compare import (
    compare_methods,
    method_scenes,
    paired_lead,
    parse_method,
)

OPTIONS = {
    "objects": "builtin",
    "min_objects": 8,
    "max_objects": 15,
    "depth_noise": "ideal",
    "masks": "geometric",
    "planner": "sq",
}


def _scene(seed, picks, attempts, placed, objects, pushes=0):
    return dict(
        seed=seed, picks=picks, attempts=attempts, placed=placed, objects=objects, pushes=pushes
    )


def _result(scenes, **options):
    return {"options": {**OPTIONS, **options}, "scenes": scenes}


def test_a_reference_that_leads_in_every_scene_has_a_lead_interval_above_zero():
    ref = _result([_scene(s, 10, 10, 10, 10) for s in range(16)])
    other = _result([_scene(s, 9, 10, 9, 10) for s in range(16)], planner="obb")
    cmp = compare_methods([("sq", [("a", ref)]), ("obb", [("b", other)])])
    lead = cmp["versus_reference"]["obb"]["gsr_lead"]
    assert lead["value"] == pytest.approx(0.1)
    assert lead["ci95"][0] > 0.0 and lead["share_above_zero"] == 1.0
    assert (lead["better"], lead["same"], lead["worse"]) == (16, 0, 0)
    assert cmp["methods"]["sq"]["gsr"] == 1.0
    assert cmp["methods"]["obb"]["gsr"] == pytest.approx(0.9)


def test_one_failure_in_sixteen_scenes_is_a_lead_whose_interval_reaches_zero():
    ref = _result([_scene(s, 10, 10, 10, 10) for s in range(16)])
    other = _result([_scene(s, 10, 11 if s == 3 else 10, 10, 10) for s in range(16)])
    lead = compare_methods([("sq", [("a", ref)]), ("c", [("b", other)])])["versus_reference"]["c"]
    g = lead["gsr_lead"]
    assert g["value"] == pytest.approx(1.0 - 160 / 161)
    assert g["ci95"][0] == 0.0 < g["ci95"][1]  # draws without scene 3 tie
    assert (g["better"], g["same"], g["worse"]) == (1, 15, 0)
    assert lead["clearance_lead"]["value"] == 0.0 and lead["clearance_lead"]["ci95"] == [0.0, 0.0]


def test_the_lead_is_pooled_not_a_mean_of_scene_ratios():
    # scene 0: 1/1 vs 0/1; scene 1: 9/10 vs 10/10 -> pooled 10/11 - 10/11 = 0, mean of scenes +0.45
    rng = np.random.default_rng(0)
    lead = paired_lead([(1, 1), (9, 10)], [(0, 1), (10, 10)], 1000, rng)
    assert lead["value"] == pytest.approx(0.0)
    assert (lead["better"], lead["worse"]) == (1, 1)


def test_scenes_pair_by_seed_and_scene_options_and_the_rest_is_listed():
    ref = _result([_scene(s, 5, 5, 5, 5) for s in (0, 1, 2)])
    held_out = _result([_scene(s, 5, 5, 5, 5) for s in (100, 101)])
    other = _result([_scene(s, 4, 5, 4, 5) for s in (1, 2, 3)])
    noisy = _result([_scene(s, 1, 5, 1, 5) for s in (0, 1, 2)], depth_noise="tof")
    cmp = compare_methods(
        [("sq", [("a", ref), ("h", held_out)]), ("obb", [("b", other)]), ("tof", [("n", noisy)])]
    )
    v = cmp["versus_reference"]["obb"]
    assert v["paired_scenes"] == 2
    assert v["reference"]["attempts"] == 10 and v["method"]["picks"] == 8
    assert any("seed 0 " in u for u in v["unpaired"])
    assert any("seed 3 " in u for u in v["unpaired"])
    assert cmp["methods"]["sq"]["scenes"] == 5
    assert cmp["versus_reference"]["tof"]["paired_scenes"] == 0  # another depth model
    assert cmp["versus_reference"]["tof"]["gsr_lead"]["value"] is None


def test_repeated_runs_of_the_same_scenes_pair_run_by_run_in_the_order_given():
    sq_1 = _result([_scene(s, 10, 10, 10, 10) for s in range(4)])
    sq_2 = _result([_scene(s, 10, 11, 10, 10) for s in range(4)])
    obb_1 = _result([_scene(s, 9, 10, 9, 10) for s in range(4)], planner="obb")
    obb_2 = _result([_scene(s, 10, 10, 10, 10) for s in range(3)], planner="obb")
    cmp = compare_methods(
        [("sq", [("a1", sq_1), ("a2", sq_2)]), ("obb", [("b1", obb_1), ("b2", obb_2)])]
    )
    v = cmp["versus_reference"]["obb"]
    assert v["paired_scenes"] == 7 and v["repeats"] == 2
    (left,) = v["unpaired"]
    assert left.startswith("sq: seed 3 (graph, ") and left.endswith("masks=geometric), run 2")
    # first runs: 40/40 against 36/40; second runs, seeds 0-2: 30/33 against 30/30
    assert v["gsr_lead"]["value"] == pytest.approx(70 / 73 - 66 / 70)
    assert (v["gsr_lead"]["better"], v["gsr_lead"]["worse"]) == (4, 3)
    assert cmp["methods"]["sq"]["scenes"] == 8 and cmp["methods"]["obb"]["attempts"] == 70


def _width(lead):
    return lead["ci95"][1] - lead["ci95"][0]


def test_running_the_same_scenes_again_alike_does_not_narrow_the_interval():
    # 12 scenes; the reference fails once in three of them. Four identical runs of each scene
    # are no more evidence than one: drawn by scene, the interval stays the one of one run
    ref = [(10, 11) if s % 4 == 0 else (10, 10) for s in range(12)]
    other = [(10, 10)] * 12
    once = paired_lead(ref, other, 2000, np.random.default_rng(0))
    ref4, other4 = ref * 4, other * 4
    scenes4 = list(range(12)) * 4
    by_scene = paired_lead(ref4, other4, 2000, np.random.default_rng(0), clusters=scenes4)
    one_by_one = paired_lead(ref4, other4, 2000, np.random.default_rng(0))
    assert by_scene["value"] == pytest.approx(once["value"])
    assert by_scene["ci95"] == pytest.approx(once["ci95"])
    assert _width(one_by_one) < 0.75 * _width(once)  # what drawing runs one by one would claim
    with pytest.raises(ValueError, match="clusters must name each"):
        paired_lead(ref, other, 200, np.random.default_rng(0), clusters=[0, 1])


def _physics_result(scenes, **options):
    """An `eval pick-physics --json` result: its scenes list their picks and count successes."""
    rows = [
        dict(
            seed=seed,
            n_objects=objects,
            attempts=attempts,
            successes=picks,
            placed=placed,
            picks=[{"outcome": "success"}] * picks,
            pushes=[{"outcome": "success"}] * pushes,
        )
        for seed, picks, attempts, placed, objects, pushes in scenes
    ]
    return {"options": {**OPTIONS, "only": [], **options}, "scenes": rows}


def test_pick_physics_runs_pair_among_themselves_not_with_graph_runs():
    ref = _physics_result([(s, 10, 10, 10, 10, 1) for s in range(8)])
    other = _physics_result([(s, 9, 10, 9, 10, 0) for s in range(8)], planner="obb")
    channels = _physics_result([(s, 1, 1, 1, 1, 0) for s in range(8)], only=["u_channel"])
    graph = _result([_scene(s, 10, 10, 10, 10) for s in range(8)])
    cmp = compare_methods(
        [
            ("sq", [("a", ref)]),
            ("obb", [("b", other)]),
            ("channels", [("c", channels)]),
            ("graph", [("g", graph)]),
        ]
    )
    v = cmp["versus_reference"]
    assert v["obb"]["paired_scenes"] == 8
    assert v["obb"]["gsr_lead"]["value"] == pytest.approx(0.1)
    assert v["obb"]["clearance_lead"]["value"] == pytest.approx(0.1)
    assert cmp["methods"]["sq"]["pushes"] == 8 and cmp["methods"]["obb"]["picks"] == 72
    assert v["channels"]["paired_scenes"] == 0  # other objects drawn: other scenes
    assert v["graph"]["paired_scenes"] == 0  # another harness
    assert any("(in-process, " in u for u in v["graph"]["unpaired"])
    assert any("(graph, " in u for u in v["graph"]["unpaired"])


def test_bad_inputs_are_clear_errors():
    ok = _result([_scene(0, 1, 1, 1, 8)])
    with pytest.raises(ValueError, match="appears twice in one run"):
        method_scenes([("a", _result([_scene(0, 1, 1, 1, 8), _scene(0, 1, 1, 1, 8)]))])
    with pytest.raises(ValueError, match="not an `rgbsq eval pick` or `eval pick-physics` result"):
        method_scenes([("x", {"gsr": 1.0})])
    with pytest.raises(ValueError, match="lacks 'placed'"):
        method_scenes([("x", _result([{"seed": 0, "picks": 1, "attempts": 1, "objects": 1}]))])
    other_set = _result([_scene(0, 1, 1, 1, 9)])
    with pytest.raises(ValueError, match="not the same scene"):
        compare_methods([("sq", [("a", ok)]), ("obb", [("b", other_set)])])
    with pytest.raises(ValueError, match="at least one other"):
        compare_methods([("sq", [("a", ok)])])
    with pytest.raises(ValueError, match="names must differ"):
        compare_methods([("sq", [("a", ok)]), ("sq", [("b", ok)])])
    with pytest.raises(ValueError, match=r"NAME=RUN\.json"):
        parse_method("sq.json")
    assert parse_method("sq=a.json,b.json")[1][1].name == "b.json"


def test_cli_writes_json_and_png_and_rejects_a_missing_file(tmp_path, capsys):
    a, b = tmp_path / "a.json", tmp_path / "b.json"
    a.write_text(json.dumps(_result([_scene(s, 3, 3, 3, 3) for s in range(4)])))
    b.write_text(json.dumps(_result([_scene(s, 2, 3, 3, 3) for s in range(4)], planner="obb")))
    out = tmp_path / "cmp.json"
    assert main(["eval", "compare", "--json", "--out", str(out), f"sq={a}", f"obb={b}"]) == 0
    printed = json.loads(capsys.readouterr().out)
    assert printed == json.loads(out.read_text())
    assert printed["versus_reference"]["obb"]["gsr_lead"]["value"] == pytest.approx(1 / 3)
    assert out.with_suffix(".png").stat().st_size > 1000
    assert main(["eval", "compare", "--out", str(out), f"sq={a}", f"obb={tmp_path}/x.json"]) == 2
    assert "cannot read" in capsys.readouterr().err
