"""``rgbsq eval fit``: SQ fitting accuracy of every method on seen and unseen objects.

The evaluation set is generated once (seeded) with the dataset writer and cached under
``.cache/rgbsq/fit_eval/u<N>_s<M>_<placement>``: ``unseen`` = objects of the test split (never
in training), ``seen`` = training objects in new scenes (other scene seeds than the training
data). Half of the pairs of each come from single-object scenes, half from clutter, its objects
stacked without overlapping (``placement="overlapping"``: the set the figures before that
placement existed were measured on, objects sinking into each other). A Gaussian depth-like
noise of ``noise_mm`` (1 mm, seeded) is added to every cloud. Pairs of one scene view are
fitted together (one batched network call per view, as the ROS node will).

Metrics per method and split (:mod:`rgbsq.metrics`): mean mRE [deg] (symmetry-aware), mTE [mm],
mCD [mm^2] (2000-point Chamfer), ``n`` fitted pairs and ``n_failed``, also for the ``isolated``
and ``clutter`` pairs alone; ``clutter_overlap`` says per split how far the clutter pairs' true
SQs overlap (:func:`clutter_overlap`). ``by_visibility`` gives the same for the pairs grouped
by how much of the object's camera-facing surface their cloud shows (:func:`visible_shares`),
with each group's share of the split's summed errors: occluded objects, whose hidden extent
no fit of the visible part can know, are told apart from misfits of well-seen ones; the
split's ``visibility`` counts the pairs per group. ``optim_only`` is costly
(seconds per instance on this CPU) and is run on the first ``max_optim`` pairs of each split
only (spread evenly, :func:`subset_index`); its ``n`` says how many, and ``optim_subset``
gives every method on those same pairs.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from rgbsq.fitting.dataset import DatasetConfig, PairArrays, generate, load_split
from rgbsq.fitting.pipeline import METHODS, FitterConfig, SceneFitter

EVAL_CACHE = Path(".cache/rgbsq/fit_eval")
#: bumped when the cached pairs gain a field: 2 added each view's floor plane (same pairs)
EVAL_SET_VERSION = 2
NOISE_MM = 1.0
#: ``by_visibility`` groups: (name, lowest share, share it stays below) of the true SQ's
#: camera-facing surface the cloud shows (:func:`visible_shares`)
VISIBILITY_GROUPS = (
    ("under_half", 0.0, 0.5),
    ("half_to_90pct", 0.5, 0.9),
    ("over_90pct", 0.9, 1.01),
)
VISIBLE_FACING_MIN = 0.2  # a surface sample faces the camera when cos(normal, to camera) > this
VISIBLE_RADIUS_M = 0.004  # ... and is seen when a cloud point lies this near (or 2 spacings)


def eval_config(n_unseen: int, n_seen: int, placement: str = "stacked") -> DatasetConfig:
    """Same catalogue and split as the training data (seed 0), other scenes (scene_seed 1)."""
    return DatasetConfig(
        n_train=n_seen,
        n_test=n_unseen,
        pairs_per_shard=100,
        scene_seed=1,
        isolated_fraction=0.5,
        placement=placement,
    )


def load_eval_set(
    n_unseen: int, n_seen: int, progress: bool = False, placement: str = "stacked"
) -> dict[str, PairArrays]:
    """Generate (first call) or load the cached evaluation pairs; {"unseen": ..., "seen": ...}."""
    root = EVAL_CACHE / f"u{n_unseen}_s{n_seen}_{placement}_v{EVAL_SET_VERSION}"
    generate(root, eval_config(n_unseen, n_seen, placement), workers=2, progress=progress)
    return {"unseen": load_split(root, "test"), "seen": load_split(root, "train")}


def _groups(data: PairArrays) -> list[np.ndarray]:
    """Indices of the pairs of each (scene, view), in order of first appearance."""
    key = data.scene.astype(np.int64) * 100 + data.view.astype(np.int64)
    # scene indices restart in every shard: split where the key changes
    cuts = np.flatnonzero(np.diff(key) != 0) + 1
    return np.split(np.arange(len(data)), cuts)


def evaluate_method(
    method: str,
    data: PairArrays,
    checkpoint_dir: str | None,
    max_pairs: int | None = None,
    noise_mm: float = NOISE_MM,
    seed: int = 0,
    threads: int = 2,
    second_look_deg: float = 0.0,
    floor_weight: float | None = None,
    outlier_std_ratio: float | None = None,
) -> tuple[np.ndarray, float, np.ndarray]:
    """Per-pair errors (n, 3) = (mRE deg, mTE mm, mCD mm^2), NaN rows for failed fits, in the
    order of ``data`` (or of :func:`subset_index` pairs when ``max_pairs`` is given); the
    mean fit time per instance [ms]; and per pair (n, 2) the data costs of the fit and of the
    true SQ under the full method's refinement objective (``InstanceFit.data_costs``; NaN
    where there is none), for :func:`objective_check`. ``threads``: torch threads and
    refinement threads (``FitterConfig.refine_workers``); the eval fit jobs, two processes
    side by side, use 1.
    ``second_look_deg``: :attr:`FitterConfig.second_look_deg` of the network methods.
    Every view's fits are given the view's floor plane (``data.floor``, when known);
    ``floor_weight``: :attr:`FitterConfig.floor_weight` (None: its default; 0: no floor);
    ``outlier_std_ratio``: :attr:`FitterConfig.outlier_std_ratio` (None: its default)."""
    from rgbsq.metrics import sq_errors
    from rgbsq.sq import Superquadric

    fitter = SceneFitter(
        FitterConfig(
            method=method,
            checkpoint_dir=checkpoint_dir,
            threads=threads,
            refine_workers=threads,
            second_look_deg=second_look_deg,
            **({} if floor_weight is None else {"floor_weight": floor_weight}),
            **({} if outlier_std_ratio is None else {"outlier_std_ratio": outlier_std_ratio}),
        )
    )
    rng = np.random.default_rng(seed)
    noise = rng.normal(size=data.points.shape) * noise_mm * 1e-3
    errs: list[tuple[float, float, float]] = []
    costs: list[tuple[float, float]] = []
    t_fit = 0.0
    groups = _groups(data)
    views = groups
    if max_pairs is not None:  # evenly spread pairs (isolated and clutter), views kept together
        keep = subset_index(len(data), max_pairs)
        groups = [np.intersect1d(g, keep) for g in views]
    for g, view in zip(groups, views, strict=True):
        if not len(g):
            continue
        inst = [(int(i), data.points[i].astype(float) + noise[i], None) for i in g]
        # the view's pairs left out of a subset still occlude the fitted ones
        ctx = [data.points[i].astype(float) + noise[i] for i in np.setdiff1d(view, g)]
        floor = data.floor[view[0]].astype(float)
        truths = {
            int(i): Superquadric(
                scales=data.scales[i].astype(float),
                shapes=data.shapes[i].astype(float),
                rotation=data.rotation[i].astype(float),
                translation=data.translation[i].astype(float),
            )
            for i in g
        }
        t0 = time.perf_counter()
        fits = fitter.fit_instances(
            inst, context=ctx, floor=floor if np.all(np.isfinite(floor)) else None, score=truths
        )
        t_fit += time.perf_counter() - t0
        for f in fits:
            t_fit -= 1e-3 * f.timings_ms.get("score", 0.0)  # the fit's time, not the scoring
            costs.append((np.nan, np.nan) if f.data_costs is None else f.data_costs)
            if f.superquadric is None:
                errs.append((np.nan, np.nan, np.nan))
                continue
            e = sq_errors(f.superquadric, truths[f.instance_id])
            errs.append((e.mre_deg, e.mte_mm, e.mcd_mm2))
    return (
        np.asarray(errs, dtype=float).reshape(-1, 3),
        1e3 * t_fit / max(len(errs), 1),
        np.asarray(costs, dtype=float).reshape(-1, 2),
    )


def subset_index(n: int, k: int) -> np.ndarray:
    """``k`` pair indices spread evenly over ``0..n-1`` (the ``optim_only`` subset)."""
    return np.unique(np.linspace(0, n - 1, min(k, n)).round().astype(int))


def summarise(errs: np.ndarray) -> dict:
    """Means (the paper's metrics), medians, ``n`` fitted and ``n_failed`` of per-pair errors.

    With nothing fitted (``n`` 0, e.g. ``--max-optim 0``) the means and medians are ``None``
    (JSON null), never NaN: NaN is not JSON and breaks the scripts that read ``--json``."""
    ok = errs[np.all(np.isfinite(errs), axis=1)]
    out: dict = {}
    for stat, fn in (("", np.mean), ("median_", np.median)):
        vals = fn(ok, axis=0) if len(ok) else [None] * 3
        for name, v in zip(("mre_deg", "mte_mm", "mcd_mm2"), vals, strict=True):
            out[stat + name] = None if v is None else round(float(v), 3)
    return {**out, "n": len(ok), "n_failed": len(errs) - len(ok)}


def visible_shares(data: PairArrays, n_samples: int = 2000, seed: int = 0) -> np.ndarray:
    """Per pair (N,) in [0, 1]: the share of its true SQ's camera-facing surface that its cloud
    shows. Of ``n_samples`` near-uniform samples of the true SQ (camera frame: the camera at
    the origin), those whose normal turns towards the camera (cos > ``VISIBLE_FACING_MIN``)
    count as seen with a cloud point within ``VISIBLE_RADIUS_M`` or two of the cloud's median
    point spacings, whichever is larger (a large object's 1 024 points lie several mm apart).
    What the other objects hide, or the image edge cuts off, is not seen; a pair with no facing
    sample gets 0."""
    from scipy.spatial import cKDTree

    from rgbsq.sq import Superquadric

    rng = np.random.default_rng(seed)
    out = np.zeros(len(data))
    for i in range(len(data)):
        pts = data.points[i].astype(float)
        pts = np.unique(pts[np.all(np.isfinite(pts), axis=1)], axis=0)
        gt = Superquadric(
            scales=data.scales[i].astype(float),
            shapes=data.shapes[i].astype(float),
            rotation=data.rotation[i].astype(float),
            translation=data.translation[i].astype(float),
        )
        samples = gt.sample_surface(n_samples, rng)
        to_cam = -samples / np.linalg.norm(samples, axis=1, keepdims=True)
        facing = np.einsum("ij,ij->i", gt.normals(samples), to_cam) > VISIBLE_FACING_MIN
        if len(pts) < 2 or not np.any(facing):
            continue
        tree = cKDTree(pts)
        spacing = float(np.median(tree.query(pts, k=2)[0][:, 1]))
        d, _ = tree.query(samples[facing], k=1)
        out[i] = float(np.mean(d <= max(VISIBLE_RADIUS_M, 2.0 * spacing)))
    return out


def by_visibility(errs: np.ndarray, shares: np.ndarray) -> dict:
    """:func:`summarise` of the pairs in each ``VISIBILITY_GROUPS`` group of ``shares`` (N,),
    with ``share_of_sum``: the group's part of the summed mRE, mTE and mCD of all fitted pairs
    (how much of the split's mean it carries)."""
    ok = np.all(np.isfinite(errs), axis=1)
    total = errs[ok].sum(axis=0)
    out = {}
    for name, lo, hi in VISIBILITY_GROUPS:
        sel = (shares >= lo) & (shares < hi)
        part = errs[sel & ok].sum(axis=0)
        out[name] = {
            **summarise(errs[sel]),
            "share_of_sum": {
                k: (round(float(p / t), 4) if t > 0 else None)
                for k, p, t in zip(("mre_deg", "mte_mm", "mcd_mm2"), part, total, strict=True)
            },
        }
    return out


def objective_check(errs: np.ndarray, costs: np.ndarray, shares: np.ndarray) -> dict:
    """Search or objective? Per pair, errors (N, 3) of :func:`evaluate_method`, data costs
    (N, 2) = (fit, true SQ) under the refinement's objective, visible shares (N,).

    ``truth_cheaper``: the pairs whose true SQ costs less than the fit (the search stopped in
    a worse minimum: more starts or iterations could find it), with ``n`` and their part of
    the summed mCD; ``truth_not_cheaper``: the others (the objective itself prefers the fit or
    cannot tell them apart: only another objective or a better prior helps). The same split
    per ``VISIBILITY_GROUPS`` group; pairs with no fit or no costs are left out (``n_scored``).
    """
    ok = np.all(np.isfinite(errs), axis=1) & np.all(np.isfinite(costs), axis=1)
    cheaper = ok & (costs[:, 1] < costs[:, 0])
    total = float(errs[ok, 2].sum())

    def part(sel: np.ndarray) -> dict:
        return {
            "n": int(np.count_nonzero(sel)),
            "mcd_share": round(float(errs[sel, 2].sum()) / total, 4) if total > 0 else None,
        }

    out: dict = {
        "n_scored": int(np.count_nonzero(ok)),
        "truth_cheaper": part(cheaper),
        "truth_not_cheaper": part(ok & ~cheaper),
        "by_visibility": {},
    }
    for name, lo, hi in VISIBILITY_GROUPS:
        sel = (shares >= lo) & (shares < hi)
        out["by_visibility"][name] = {
            "truth_cheaper": part(cheaper & sel),
            "truth_not_cheaper": part(ok & ~cheaper & sel),
        }
    return out


def visibility_counts(shares: np.ndarray) -> dict:
    """Pairs per ``VISIBILITY_GROUPS`` group, and the mean share."""
    out: dict = {
        name: int(np.count_nonzero((shares >= lo) & (shares < hi)))
        for name, lo, hi in VISIBILITY_GROUPS
    }
    out["mean_share"] = round(float(shares.mean()), 4) if len(shares) else None
    return out


@dataclass(frozen=True)
class _FitJob:
    """One (method, split) evaluation of :func:`run_eval`, as sent to a worker process.

    shares: :func:`visible_shares` of the split's pairs (N,)."""

    method: str
    split: str
    n_unseen: int
    n_seen: int
    checkpoint_dir: str | None
    max_optim: int
    placement: str
    second_look_deg: float
    floor_weight: float
    outlier_std_ratio: float
    shares: np.ndarray


def _job(job: _FitJob) -> tuple[tuple[str, str], dict]:
    """One (method, split) evaluation; runs in a worker process (one torch thread)."""
    import torch

    from rgbsq.errors import MissingResourceError

    torch.set_num_threads(1)
    method, split, max_optim = job.method, job.split, job.max_optim
    data = load_eval_set(job.n_unseen, job.n_seen, placement=job.placement)[split]
    cap = max_optim if method == "optim_only" else None
    try:
        errs, ms, costs = evaluate_method(
            method,
            data,
            job.checkpoint_dir,
            max_pairs=cap,
            threads=1,
            second_look_deg=job.second_look_deg,
            floor_weight=job.floor_weight,
            outlier_std_ratio=job.outlier_std_ratio,
        )
    except MissingResourceError as exc:
        return (method, split), {"missing": str(exc)}
    index = subset_index(len(data), cap) if cap is not None else np.arange(len(data))
    clutter = data.clutter[index].astype(bool)
    sub = errs if cap is not None else errs[subset_index(len(data), max_optim)]
    return (method, split), {
        "all": {
            **summarise(errs),
            "fit_ms_per_instance": round(ms, 1),
            "isolated": summarise(errs[~clutter]),
            "clutter": summarise(errs[clutter]),
            "by_visibility": by_visibility(errs, job.shares[index]),
            "objective_check": objective_check(errs, costs, job.shares[index]),
        },
        # every method on the pairs optim_only was run on
        "subset": summarise(sub),
    }


def clutter_overlap(data: PairArrays) -> dict:
    """How far the clutter pairs' true SQs sink into each other: per clutter pair, the share of
    its surface inside the SQ of another pair of the same view
    (:func:`rgbsq.fitting.dataset_synth.surface_inside_shares`; objects no pair shows are not
    counted); ``pairs``, the mean share and the fraction of pairs above 10 % and 30 %."""
    from rgbsq.fitting.dataset_synth import surface_inside_shares
    from rgbsq.sq import Superquadric

    shares = []
    for g in _groups(data):
        if len(g) < 2 or not data.clutter[g[0]]:
            continue
        sqs = [
            Superquadric(
                scales=data.scales[i].astype(float),
                shapes=data.shapes[i].astype(float),
                rotation=data.rotation[i].astype(float),
                translation=data.translation[i].astype(float),
            )
            for i in g
        ]
        shares.extend(surface_inside_shares(sqs).tolist())
    v = np.asarray(shares)
    if not len(v):
        return {"pairs": 0, "mean_inside": None, "over_10pct": None, "over_30pct": None}
    return {
        "pairs": len(v),
        "mean_inside": round(float(v.mean()), 4),
        "over_10pct": round(float(np.mean(v > 0.1)), 4),
        "over_30pct": round(float(np.mean(v > 0.3)), 4),
    }


def _png(result: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = [m for m, v in result["methods"].items() if "unseen" in v]
    metrics = [("mre_deg", "mRE [deg]"), ("mte_mm", "mTE [mm]"), ("mcd_mm2", "mCD [mm²]")]
    fig, axes = plt.subplots(1, 4, figsize=(17, 4))
    x = np.arange(len(names))
    for ax, (key, label) in zip(axes[:3], metrics, strict=True):
        for j, split in enumerate(("seen", "unseen")):
            vals = [result["methods"][m][split][key] for m in names]
            vals = [np.nan if v is None else v for v in vals]  # nothing fitted: no bar
            ax.bar(x + (j - 0.5) * 0.38, vals, 0.38, label=split)
        ax.set_xticks(x, names, rotation=30, ha="right")
        ax.set_title(label)
        if key == "mcd_mm2":
            ax.set_yscale("log")
        ax.grid(True, axis="y", alpha=0.3)
    axes[0].legend()
    # the unseen mean mCD in two parts: pairs whose truth the refinement's objective rates
    # cheaper than the fit (a better search could find it) and the others
    ax = axes[3]
    bottom = np.zeros(len(names))
    parts = (("truth_cheaper", "truth cheaper (search)"), ("truth_not_cheaper", "not (objective)"))
    for part, label in parts:
        vals = []
        for m in names:
            u = result["methods"][m]["unseen"]
            share = (u.get("objective_check") or {}).get(part, {}).get("mcd_share")
            vals.append(np.nan if share is None or u["mcd_mm2"] is None else share * u["mcd_mm2"])
        ax.bar(x, vals, 0.6, bottom=np.nan_to_num(bottom), label=label)
        bottom = bottom + np.nan_to_num(vals)
    ax.set_xticks(x, names, rotation=30, ha="right")
    ax.set_title("unseen mCD [mm²], objective check")
    ax.grid(True, axis="y", alpha=0.3)
    ax.legend()
    fig.suptitle("SQ fitting on seen / unseen objects (rgbsq eval fit)")
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.stem + ".tmp.png")
    fig.savefig(tmp, dpi=100)
    plt.close(fig)
    tmp.replace(path)


def run_eval(
    checkpoint_dir: str | None = None,
    n_unseen: int = 500,
    n_seen: int = 100,
    methods: list[str] | None = None,
    png: str | None = "runs/eval_fit.png",
    progress: bool = False,
    max_optim: int = 50,
    workers: int = 2,
    placement: str = "stacked",
    second_look_deg: float = 0.0,
    floor_weight: float | None = None,
    outlier_std_ratio: float | None = None,
) -> dict:
    """Evaluate ``methods`` (default all of METHODS); returns the ``--json`` dict.

    ``second_look_deg``: the network methods' :attr:`FitterConfig.second_look_deg` (echoed).
    ``floor_weight``: every method's :attr:`FitterConfig.floor_weight` (None: its default;
    0: the floor is not used; echoed). ``outlier_std_ratio``: every method's
    :attr:`FitterConfig.outlier_std_ratio` (None: its default; echoed).

    ``placement``: how the evaluation scenes' clutter is made
    (:func:`rgbsq.fitting.dataset_synth.random_scene`); ``"overlapping"`` gives the set the
    figures before the stacked placement were measured on."""
    from tqdm import tqdm

    ratio = (
        FitterConfig().outlier_std_ratio if outlier_std_ratio is None else float(outlier_std_ratio)
    )
    FitterConfig(outlier_std_ratio=ratio)  # out of range: refused before any work
    t0 = time.perf_counter()
    sets = load_eval_set(n_unseen, n_seen, progress=progress, placement=placement)
    todo = methods or list(METHODS)
    fw = FitterConfig().floor_weight if floor_weight is None else float(floor_weight)
    shares = {k: visible_shares(v) for k, v in sets.items()}
    jobs = [
        _FitJob(
            m,
            split,
            n_unseen,
            n_seen,
            checkpoint_dir,
            max_optim,
            placement,
            second_look_deg,
            fw,
            ratio,
            shares[split],
        )
        for m in todo
        for split in ("seen", "unseen")
    ]
    jobs.sort(key=lambda j: j.method != "optim_only")  # the slowest first
    results: dict = {}
    bar = tqdm(total=len(jobs), desc="eval fit", disable=not progress)
    if workers > 1:
        import multiprocessing as mp

        with mp.get_context("spawn").Pool(workers) as pool:
            for key, val in pool.imap_unordered(_job, jobs):
                results[key] = val
                bar.update(1)
    else:
        for j in jobs:
            key, val = _job(j)
            results[key] = val
            bar.update(1)
    bar.close()
    out: dict = {"methods": {}, "optim_subset": {}}
    for m in todo:
        vals = {split: results[(m, split)] for split in ("seen", "unseen")}
        missing = [v["missing"] for v in vals.values() if "missing" in v]
        if missing:
            out["methods"][m] = out["optim_subset"][m] = {"missing": missing[0]}
            continue
        out["methods"][m] = {k: v["all"] for k, v in vals.items()}
        out["optim_subset"][m] = {k: v["subset"] for k, v in vals.items()}
    out["n_pairs"] = {k: len(v) for k, v in sets.items()}
    out["noise_mm"] = NOISE_MM
    out["placement"] = placement
    out["second_look_deg"] = second_look_deg
    out["floor_weight"] = fw
    out["outlier_std_ratio"] = ratio
    out["clutter_overlap"] = {k: clutter_overlap(v) for k, v in sets.items()}
    out["visibility"] = {k: visibility_counts(v) for k, v in shares.items()}
    out["wall_s"] = round(time.perf_counter() - t0, 1)
    if png:
        _png(out, Path(png))
        out["png"] = png
    return out
