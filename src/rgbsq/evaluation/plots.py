"""PNG figures: the evaluation summary, and one camera view per pick with SQs and the grasp."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from rgbsq.cell.attribution import target_object_name
from rgbsq.cell.records import TIME_KEYS, PickRecord
from rgbsq.geometry.transforms import invert_transform, transform_points
from rgbsq.sim.config import CellConfig
from rgbsq.sq import Superquadric


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def summary_figure(result: Mapping[str, Any], path: Path) -> Path:
    """Per-scene GSR / clearance bars and the mean time per pick split by stage."""
    plt = _plt()
    scenes = result["scenes"]
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(11, 4))
    x = np.arange(len(scenes))
    gsr = [s["gsr"] if s["gsr"] is not None else 0.0 for s in scenes]
    clr = [s["clearance"] if s["clearance"] is not None else 0.0 for s in scenes]
    ax1.bar(x - 0.2, gsr, 0.4, label="GSR")
    ax1.bar(x + 0.2, clr, 0.4, label="clearance")
    ax1.set_xticks(x, [f"s{s['seed']}" for s in scenes])
    ax1.set_ylim(0, 1.05)
    ax1.set_title(
        f"{result.get('pipeline', '')}: GSR {_fmt(result['gsr'])}, "
        f"clearance {_fmt(result['clearance'])}"
    )
    ax1.legend()
    t = result["time_per_pick_s"]
    bottom = 0.0
    for key in TIME_KEYS:
        v = t.get(key) or 0.0
        ax2.bar([0], [v], bottom=bottom, label=f"{key} {v:.2f} s")
        bottom += v
    ax2.set_xticks([])
    ax2.set_ylabel("s per pick (motion = robot seconds)")
    ax2.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return Path(path)


def _fmt(v) -> str:
    return "n/a" if v is None else f"{v:.2f}"


def project(points_world: np.ndarray, K: np.ndarray, T_world_camera: np.ndarray) -> np.ndarray:
    """Pixel coordinates (N, 2) of world points (N, 3); NaN behind the camera."""
    pc = transform_points(invert_transform(T_world_camera), points_world)
    uv = (K @ pc.T).T
    with np.errstate(divide="ignore", invalid="ignore"):
        out = uv[:, :2] / uv[:, 2:3]
    out[pc[:, 2] <= 1e-6] = np.nan
    return out


def pick_figure(
    record: PickRecord, image: np.ndarray | None, cell: CellConfig, path: Path, title: str
) -> Path:
    """Camera view (the image the grasp was planned from, if saved) with every SQ of the scene
    projected as surface dots and the chosen grasp (fingers, approach) drawn in; a push is an
    orange arrow from where the fingertips start to where the drag ends."""
    plt = _plt()
    K, T_wc = cell.camera.K, cell.camera.T_world_camera
    fig, ax = plt.subplots(figsize=(7, 5.4))
    if image is not None:
        ax.imshow(image)
    else:
        ax.set_facecolor("0.2")
    ax.set_xlim(0, cell.camera.width)
    ax.set_ylim(cell.camera.height, 0)
    cmap = plt.get_cmap("tab20")
    rng = np.random.default_rng(0)
    for k, d in enumerate(record.scene):
        sq = Superquadric.from_dict(
            {n: d[n] for n in ("scales", "shapes", "rotation", "translation")}
        )
        uv = project(sq.sample_surface(400, rng=rng), K, T_wc)
        ax.scatter(uv[:, 0], uv[:, 1], s=1.5, color=cmap(k % 20), alpha=0.6)
        c = project(sq.translation[None], K, T_wc)[0]
        ax.text(c[0], c[1], str(d.get("instance_id", "")), color="w", fontsize=7)
    g = record.grasp
    if g:
        from rgbsq.geometry.transforms import rotation_from_quat_xyzw

        R = rotation_from_quat_xyzw(g["quaternion_xyzw"])
        p = np.asarray(g["position"])
        half = 0.5 * float(g["width"])
        fingers = np.stack([p - half * R[:, 0], p + half * R[:, 0]])
        back = np.stack([p, p - 0.08 * R[:, 2]])
        uf, ub = project(fingers, K, T_wc), project(back, K, T_wc)
        ax.plot(uf[:, 0], uf[:, 1], "-o", color="lime", lw=3, ms=6)
        ax.plot(ub[:, 0], ub[:, 1], "--", color="yellow", lw=2)
    push = record.extra.get("push") if isinstance(record.extra, dict) else None
    if push:  # a push: where the fingertips start and where the drag ends
        a = np.asarray(push["start"], dtype=float)
        b = a + float(push["distance"]) * np.asarray(push["direction"], dtype=float)
        ua, ub = project(np.stack([a, b]), K, T_wc)
        ax.annotate("", xy=ub, xytext=ua, arrowprops={"color": "orange", "lw": 3})
    ax.set_title(title, fontsize=9)
    ax.axis("off")
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return Path(path)


def load_png(path: str | None) -> np.ndarray | None:
    if not path or not Path(path).is_file():
        return None
    import matplotlib.image as mpimg

    return mpimg.imread(path)


def pick_figures(
    records: Sequence[PickRecord], cell: CellConfig, out_dir: Path, note: str
) -> list[Path]:
    out = []
    for r in records:
        name = target_object_name(r.extra)
        what = f" [{name.split('/')[-1]}]" if name else ""
        title = f"round {r.attempt}: {r.outcome}{what} {r.reason[:60]}\n{note[:90]}"
        path = Path(out_dir) / f"pick_{r.attempt:02d}.png"
        out.append(pick_figure(r, load_png(r.extra.get("image")), cell, path, title))
    return out
