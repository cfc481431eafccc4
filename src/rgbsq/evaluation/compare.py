"""Paired comparison of pick evaluations on the same scenes (``rgbsq eval compare``).

It reads the results of ``rgbsq eval pick`` (the node graph) and of ``rgbsq eval pick-physics``
(the same planners and perception in one process, several times faster, so a comparison can
afford many more scenes). Scenes pair only within one harness.

One run per planner over 8 scenes gives Wilson intervals (:func:`rgbsq.evaluation.metrics.
wilson_ci95`) 6 or more points wide near a GSR of 1.0 (82 of 83: [0.935, 0.998]). Those of
two planners overlap even when one of them leads in every scene. The planners ran on the same
scenes, though, and much of a run's spread comes from the scenes: some are harder than others
for every planner. So this module pairs the scenes of each method with those of the reference
method. A scene is the same where its harness, its seed and the run options that build it
(object set, object counts, depth noise, mask backend, and for ``pick-physics`` the objects it
drew ``--only``) are equal. For each method it reports the
reference's lead, the pooled GSR (and clearance) of the reference minus that of the method
over the paired scenes, with a 95 % percentile bootstrap interval: the paired scenes are drawn
with replacement, and each draw pools its picks and attempts again. It also counts the scenes
where the reference did better, the same or worse.

A method may pool several runs: default scenes and held-out ones, say, or the same scenes run
again. Near a GSR of 1.0 one run per planner cannot tell 98 % from 97 %, and the simulator
does not repeat itself (physics and ROS timing), so repeated runs of the same scenes are more
draws. The k-th time a scene appears among a method's runs (in the order the files are given)
pairs with its k-th time in the other method's: ``sq=a1.json,a2.json obb=b1.json,b2.json``
pairs a1 with b1 and a2 with b2, scene by scene. The bootstrap then draws scenes, each with
all its paired repeats: runs of one scene share its difficulty, so drawing them one by one
would read them as more independent scenes than there are, and the interval too narrow.
Scenes without a partner are listed and left out of the lead.
"""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from rgbsq.evaluation.metrics import overall

#: the run options that decide which scene a seed builds (``EvalOptions`` and
#: ``PickPhysicsOptions`` field names; ``only`` is pick-physics' own)
SCENE_OPTIONS = ("objects", "min_objects", "max_objects", "depth_noise", "masks", "only")

#: the harness names of the scene keys
GRAPH, IN_PROCESS = "graph", "in-process"

#: (seed, harness, the SCENE_OPTIONS values as strings, repeat): ``repeat`` k counts the
#: earlier times the same scene appeared among one method's runs
SceneKey = tuple


@dataclass(frozen=True)
class SceneCounts:
    """One scene's pick counts: ``picks`` successful of ``attempts``; ``placed`` of ``objects``
    in the target bin; ``pushes``; ``source``: the result file it came from."""

    picks: int
    attempts: int
    placed: int
    objects: int
    pushes: int
    source: str


def harness_of(result: Mapping[str, Any]) -> str:
    """:data:`IN_PROCESS` for an ``eval pick-physics`` result (its scenes list their picks),
    else :data:`GRAPH` (``eval pick``: its scenes count them)."""
    scenes = result.get("scenes") or [{}]
    return IN_PROCESS if isinstance(scenes[0].get("picks"), list) else GRAPH


def scene_key(
    options: Mapping[str, Any], scene: Mapping[str, Any], harness: str = GRAPH, repeat: int = 0
) -> SceneKey:
    """(seed, harness, then the :data:`SCENE_OPTIONS` values, then ``repeat``) of a scene of a
    run with ``options``; an option a harness does not have is ``None``, an empty ``only``
    too."""
    values = []
    for k in SCENE_OPTIONS:
        v = options.get(k)
        if isinstance(v, list | tuple):
            v = sorted(v) if v else None
        values.append(str(v))
    return (int(scene["seed"]), harness, *values, int(repeat))


def same_scene(key: SceneKey) -> SceneKey:
    """The key without its repeat index: every run of one scene."""
    return key[:-1]


def describe_key(key: SceneKey) -> str:
    """A scene key for people: "seed 3 (graph, objects=builtin, ..., masks=geometric)", with
    ", run 2" for its second appearance; options that are None are left out."""
    rest = ", ".join(
        f"{k}={v}" for k, v in zip(SCENE_OPTIONS, key[2:-1], strict=True) if v != "None"
    )
    run = f", run {key[-1] + 1}" if key[-1] else ""
    return f"seed {key[0]} ({key[1]}, {rest}){run}"


def _counts(harness: str, scene: Mapping[str, Any], source: str) -> SceneCounts:
    """One scene's counts from either harness' scene record (KeyError when a field lacks)."""
    if harness == IN_PROCESS:
        return SceneCounts(
            picks=int(scene["successes"]),
            attempts=int(scene["attempts"]),
            placed=int(scene["placed"]),
            objects=int(scene["n_objects"]),
            pushes=len(scene.get("pushes", ())),
            source=source,
        )
    return SceneCounts(
        picks=int(scene["picks"]),
        attempts=int(scene["attempts"]),
        placed=int(scene["placed"]),
        objects=int(scene["objects"]),
        pushes=int(scene.get("pushes", 0)),
        source=source,
    )


def method_scenes(results: Sequence[tuple[str, Mapping[str, Any]]]) -> dict[SceneKey, SceneCounts]:
    """The scenes of one method's runs ((source name, ``eval pick`` or ``eval pick-physics``
    result) pairs) by key; a scene that appears again gets the next repeat index.

    Raises ValueError when a result lacks the fields of either, or when one result lists a
    scene twice.
    """
    scenes: dict[SceneKey, SceneCounts] = {}
    seen: dict[SceneKey, int] = {}  # same_scene key -> times it appeared so far
    for source, result in results:
        if not isinstance(result, Mapping) or "scenes" not in result or "options" not in result:
            raise ValueError(
                f"{source}: not an `rgbsq eval pick` or `eval pick-physics` result "
                "(no scenes / options)"
            )
        harness = harness_of(result)
        in_this: set[SceneKey] = set()
        for scene in result["scenes"]:
            try:
                first = scene_key(result["options"], scene, harness)
                counts = _counts(harness, scene, source)
            except KeyError as err:
                raise ValueError(f"{source}: a scene lacks {err}") from None
            base = same_scene(first)
            if base in in_this:
                raise ValueError(f"{source}: {describe_key(first)} appears twice in one run")
            in_this.add(base)
            repeat = seen.get(base, 0)
            seen[base] = repeat + 1
            scenes[scene_key(result["options"], scene, harness, repeat)] = counts
    return scenes


#: the run figures of :func:`rgbsq.evaluation.metrics.overall` a comparison reports per method
POOLED_KEYS = (
    "gsr",
    "gsr_ci95",
    "clearance",
    "clearance_ci95",
    "picks",
    "attempts",
    "placed",
    "objects",
    "pushes",
)


def pooled(scenes: Sequence[SceneCounts]) -> dict[str, Any]:
    """GSR and clearance pooled over ``scenes`` with 95 % Wilson intervals, as ``eval pick``
    pools its own scenes (:func:`rgbsq.evaluation.metrics.overall`), and the scene count."""
    figures = overall([dataclasses.asdict(s) for s in scenes], [])
    return {"scenes": len(scenes), **{k: figures[k] for k in POOLED_KEYS}}


def _ratio(num: np.ndarray, den: np.ndarray) -> np.ndarray:
    """num / den elementwise, NaN where den is 0."""
    num = np.asarray(num, dtype=float)
    den = np.asarray(den, dtype=float)
    out = np.full(np.broadcast(num, den).shape, np.nan)
    np.divide(num, den, out=out, where=den > 0)
    return out


def paired_lead(
    ref: Sequence[tuple[int, int]],
    other: Sequence[tuple[int, int]],
    draws: int,
    rng: np.random.Generator,
    clusters: Sequence[Any] | None = None,
) -> dict[str, Any]:
    """The reference's lead in a pooled ratio over paired scenes.

    ref, other: per paired scene, (successes, trials) of the reference and of the method, in
    the same scene order. clusters: per paired scene, the scene it is a run of (repeated runs
    of one scene share it; None: every paired scene its own). Returns ``value`` (pooled
    reference ratio minus pooled method ratio; None when either has no trials), ``ci95`` (2.5
    and 97.5 percentiles over ``draws`` bootstrap draws of the clusters, each with all its
    paired scenes; draws where either side has no trials are left out),
    ``share_above_zero`` (the share of the draws where the reference leads) and the per-scene
    counts ``better`` / ``same`` / ``worse`` (the reference's scene ratio against the method's;
    scenes where either has no trials count in ``undecided``).
    """
    a = np.asarray(ref, dtype=float).reshape(-1, 2)
    b = np.asarray(other, dtype=float).reshape(-1, 2)
    if a.shape != b.shape:
        raise ValueError(f"paired scenes differ in number: {len(a)} and {len(b)}")
    n = len(a)
    per_scene = _ratio(a[:, 0], a[:, 1]) - _ratio(b[:, 0], b[:, 1])
    decided = np.isfinite(per_scene)
    out: dict[str, Any] = {
        "value": None,
        "ci95": None,
        "share_above_zero": None,
        "better": int(np.sum(per_scene[decided] > 1e-12)),
        "same": int(np.sum(np.abs(per_scene[decided]) <= 1e-12)),
        "worse": int(np.sum(per_scene[decided] < -1e-12)),
        "undecided": int(np.sum(~decided)),
    }
    if n == 0:
        return out
    value = _ratio(a[:, 0].sum(), a[:, 1].sum()) - _ratio(b[:, 0].sum(), b[:, 1].sum())
    if not np.isfinite(value):
        return out
    if clusters is not None and len(clusters) != n:
        raise ValueError(f"clusters must name each of the {n} paired scenes, got {len(clusters)}")
    # per-cluster sums (m, 2): a draw of clusters pools the counts of all their scenes
    labels = np.arange(n) if clusters is None else _cluster_labels(clusters)
    m = int(labels.max()) + 1
    a_c = np.zeros((m, 2))
    b_c = np.zeros((m, 2))
    np.add.at(a_c, labels, a)
    np.add.at(b_c, labels, b)
    idx = rng.integers(0, m, size=(draws, m))  # (draws, m) cluster indices
    lead = _ratio(a_c[idx, 0].sum(1), a_c[idx, 1].sum(1)) - _ratio(
        b_c[idx, 0].sum(1), b_c[idx, 1].sum(1)
    )
    lead = lead[np.isfinite(lead)]
    out["value"] = float(value)
    if len(lead):
        out["ci95"] = [float(np.percentile(lead, 2.5)), float(np.percentile(lead, 97.5))]
        out["share_above_zero"] = float(np.mean(lead > 1e-12))
    return out


def _cluster_labels(clusters: Sequence[Any]) -> np.ndarray:
    """0..m-1 labels (n,) of hashable cluster names, numbered in order of first appearance."""
    index: dict[Any, int] = {}
    return np.array([index.setdefault(c, len(index)) for c in clusters], dtype=np.int64)


def compare_methods(
    methods: Sequence[tuple[str, Sequence[tuple[str, Mapping[str, Any]]]]],
    draws: int = 10_000,
    seed: int = 0,
) -> dict[str, Any]:
    """Compare methods (name, its (source, result) pairs) with the first one.

    Returns ``{"reference", "methods": {name: pooled figures of all its scenes},
    "versus_reference": {name: {"paired_scenes", "unpaired", "reference", "method",
    "gsr_lead", "clearance_lead"}}, "bootstrap": {"draws", "seed"}}``: ``reference`` and
    ``method`` are the pooled figures over the paired scenes only, the leads as
    :func:`paired_lead` (repeated runs of a scene drawn together), ``repeats`` the most runs
    of one paired scene. Raises ValueError for fewer than two methods, a name used twice, a
    bad result, or a paired scene whose object count differs between the methods (then the
    same key did not build the same scene).
    """
    if len(methods) < 2:
        raise ValueError("compare needs a reference and at least one other method")
    names = [name for name, _ in methods]
    if len(set(names)) != len(names):
        raise ValueError(f"method names must differ, got {names}")
    if draws < 100:
        raise ValueError(f"draws must be >= 100, got {draws}")
    scenes = {name: method_scenes(results) for name, results in methods}
    ref_name = names[0]
    ref = scenes[ref_name]
    rng = np.random.default_rng(seed)
    versus: dict[str, Any] = {}
    for name in names[1:]:
        other = scenes[name]
        keys = sorted(set(ref) & set(other))
        for k in keys:
            if ref[k].objects != other[k].objects:
                raise ValueError(
                    f"{describe_key(k)}: {ref[k].objects} objects for {ref_name} but "
                    f"{other[k].objects} for {name}: not the same scene"
                )
        unpaired = [f"{ref_name}: {describe_key(k)}" for k in sorted(set(ref) - set(other))]
        unpaired += [f"{name}: {describe_key(k)}" for k in sorted(set(other) - set(ref))]
        clusters = [same_scene(k) for k in keys]
        versus[name] = {
            "paired_scenes": len(keys),
            "repeats": max((k[-1] + 1 for k in keys), default=0),
            "unpaired": unpaired,
            "reference": pooled([ref[k] for k in keys]),
            "method": pooled([other[k] for k in keys]),
            "gsr_lead": paired_lead(
                [(ref[k].picks, ref[k].attempts) for k in keys],
                [(other[k].picks, other[k].attempts) for k in keys],
                draws,
                rng,
                clusters,
            ),
            "clearance_lead": paired_lead(
                [(min(ref[k].placed, ref[k].objects), ref[k].objects) for k in keys],
                [(min(other[k].placed, other[k].objects), other[k].objects) for k in keys],
                draws,
                rng,
                clusters,
            ),
        }
    return {
        "reference": ref_name,
        "methods": {name: pooled(list(scenes[name].values())) for name in names},
        "versus_reference": versus,
        "bootstrap": {"draws": int(draws), "seed": int(seed)},
    }


def parse_method(text: str) -> tuple[str, list[Path]]:
    """``NAME=RUN.json[,RUN.json...]`` -> (NAME, paths). Raises ValueError when malformed."""
    name, sep, files = text.partition("=")
    paths = [Path(f) for f in files.split(",") if f]
    if not sep or not name or not paths:
        raise ValueError(f"expected NAME=RUN.json[,RUN.json...], got {text!r}")
    return name, paths


def load_results(paths: Sequence[Path]) -> list[tuple[str, dict[str, Any]]]:
    """(path, parsed JSON) of each result file; ValueError naming the file when unreadable."""
    out = []
    for p in paths:
        try:
            out.append((str(p), json.loads(Path(p).read_text())))
        except (OSError, json.JSONDecodeError) as err:
            raise ValueError(f"{p}: cannot read a pick evaluation result ({err})") from None
    return out


_LABELS = {"gsr_lead": "GSR", "clearance_lead": "clearance"}


def comparison_figure(comparison: Mapping[str, Any], path: Path) -> Path:
    """PNG: each method's pooled GSR and clearance with Wilson intervals (left), and the
    reference's paired lead over each method with its bootstrap interval (right)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    methods = comparison["methods"]
    names = list(methods)
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(11, 4))
    x = np.arange(len(names))
    for offset, key, label in ((-0.2, "gsr", "GSR"), (0.2, "clearance", "clearance")):
        vals = [methods[n][key] or 0.0 for n in names]
        cis = [methods[n][f"{key}_ci95"] or [0.0, 0.0] for n in names]
        err = np.array(
            [
                [v - lo for v, (lo, _) in zip(vals, cis, strict=True)],
                [hi - v for v, (_, hi) in zip(vals, cis, strict=True)],
            ]
        )
        ax1.bar(x + offset, vals, 0.4, yerr=np.clip(err, 0, None), capsize=3, label=label)
    ax1.set_xticks(x, names)
    lows = [ci[0] for n in names for k in ("gsr", "clearance") if (ci := methods[n][f"{k}_ci95"])]
    ax1.set_ylim(max(0.0, min(lows, default=0.0) - 0.1), 1.02)
    ax1.set_title("pooled over all scenes (95 % Wilson)")
    ax1.legend(loc="lower right")
    versus = comparison["versus_reference"]
    rows = [(n, key) for n in versus for key in ("gsr_lead", "clearance_lead")]
    for i, (n, key) in enumerate(rows):
        lead = versus[n][key]
        if lead["value"] is None:
            continue
        lo, hi = lead["ci95"] or (lead["value"], lead["value"])
        ax2.errorbar(
            lead["value"], i, xerr=[[lead["value"] - lo], [hi - lead["value"]]], fmt="o", capsize=4
        )
    ax2.axvline(0.0, color="grey", lw=1)
    ax2.set_yticks(range(len(rows)), [f"vs {n}: {_LABELS[k]}" for n, k in rows])
    ax2.set_xlabel(f"{comparison['reference']} minus method (paired scenes)")
    ax2.set_title("lead of the reference (95 % bootstrap over scenes)")
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return Path(path)
