"""PCD-SQ dataset writer (rgbsq.fitting.dataset): split by identity, resumable, atomic."""

import json

import numpy as np
import pytest

from rgbsq.errors import ConfigError, MissingResourceError
from rgbsq.fitting import dataset_synth as ds
from rgbsq.fitting.dataset import DatasetConfig, generate, load_split, split_object_ids

CFG = DatasetConfig(
    n_train=40,
    n_test=20,
    pairs_per_shard=20,
    n_points=64,
    n_catalogue=30,
    clutter_objects=(3, 4),
    n_views=2,
)


def test_split_is_disjoint_and_deterministic():
    a = split_object_ids(100, 0.2, 3)
    assert a == split_object_ids(100, 0.2, 3)
    assert not set(a["train"]) & set(a["test"])
    assert len(a["test"]) == 20 and len(a["train"]) + len(a["test"]) == 100


def test_generate_resume_and_split_by_identity(tmp_path):
    out = tmp_path / "d"
    m1 = generate(out, CFG, workers=1, progress=False, max_shards=1)
    assert len(m1["shards"]) == 1
    first = sorted(out.glob("train/*.npz"))[0]
    mtime = first.stat().st_mtime_ns
    m2 = generate(out, CFG, workers=1, progress=False)  # resumes: only the missing shards
    assert len(m2["shards"]) == 3
    assert first.stat().st_mtime_ns == mtime  # the finished shard was not rewritten
    assert m2["runs"][-1]["new_shards"] == 2
    assert not list(out.rglob("*.tmp*"))  # atomic writes leave no temporaries
    # a complete dataset is only read: parallel evaluation workers load it at the same time
    man_mtime = (out / "manifest.json").stat().st_mtime_ns
    assert len(generate(out, CFG, workers=1, progress=False)["shards"]) == 3
    assert (out / "manifest.json").stat().st_mtime_ns == man_mtime
    manifest = json.loads((out / "manifest.json").read_text())
    tr, te = load_split(out, "train"), load_split(out, "test")
    assert len(tr) == 40 and len(te) == 20
    assert set(tr.object_id.tolist()) <= set(manifest["object_ids"]["train"])
    assert set(te.object_id.tolist()) <= set(manifest["object_ids"]["test"])
    assert tr.points.shape == (40, 64, 3) and np.isfinite(tr.points).all()
    assert tr.clutter.any() and (~tr.clutter).any()
    # rotations are proper, clouds lie near their GT surface (same camera frame)
    det = np.linalg.det(tr.rotation.astype(float))
    assert np.allclose(det, 1.0, atol=1e-4)
    for i in range(0, 40, 7):
        local = (tr.points[i] - tr.translation[i]) @ tr.rotation[i]
        lf = np.log(np.linalg.norm(local / tr.scales[i], axis=1))  # cheap sanity: inside 2x box
        assert (lf < np.log(2.0 * np.sqrt(3))).all()


def test_changed_config_refused_and_missing_dataset(tmp_path):
    generate(tmp_path, CFG, workers=1, progress=False, max_shards=1)
    with pytest.raises(ConfigError):
        generate(tmp_path, DatasetConfig(n_train=41), workers=1, progress=False, max_shards=0)
    with pytest.raises(MissingResourceError):
        load_split(tmp_path / "nothing", "train")


def test_rendered_cloud_lies_on_the_visible_surface():
    rng = np.random.default_rng(0)
    cat = ds.make_catalogue(5, seed=1)
    objs = ds.random_scene(rng, cat, np.arange(5), 1)
    T_wc = ds.view_poses(rng, 1)[0]
    clouds = ds.render_partial_clouds(objs, T_wc, 10)
    pts_cam = clouds[0]
    o = objs[0]
    pts_world = pts_cam @ T_wc[:3, :3].T + T_wc[:3, 3]
    local = (pts_world - o.T_world_sq[:3, 3]) @ o.T_world_sq[:3, :3]
    unit = local / o.scales
    radial_surface = ds.radial_surface(
        unit / np.linalg.norm(unit, axis=1, keepdims=True), o.scales, o.shapes
    )
    # tessellation error only: the hits lie within 3 % of the radial surface distance
    ratio = np.linalg.norm(local, axis=1) / np.linalg.norm(radial_surface, axis=1)
    assert np.all(np.abs(ratio - 1) < 0.03)
    # only the camera-facing side is seen: all points are above the SQ centre's depth plane
    assert np.median(pts_cam[:, 2]) < (np.linalg.inv(T_wc) @ np.r_[o.T_world_sq[:3, 3], 1])[2]


@pytest.mark.slow
def test_cell_source_pairs_lie_on_gt_surface(tmp_path):
    pytest.importorskip("pybullet")
    from rgbsq.sq import Superquadric

    cfg = DatasetConfig(
        source="cell",
        n_train=0,
        n_test=6,
        pairs_per_shard=6,
        n_points=128,
        n_views=2,
        clutter_objects=(3, 3),
    )
    generate(tmp_path, cfg, workers=1, progress=False)
    te = load_split(tmp_path, "test")
    manifest = json.loads((tmp_path / "manifest.json").read_text())
    assert len(te) == 6 and set(te.object_id.tolist()) <= set(manifest["object_ids"]["test"])
    for i in range(6):
        gt = Superquadric(
            scales=te.scales[i].astype(float),
            shapes=te.shapes[i].astype(float),
            rotation=te.rotation[i].astype(float),
            translation=te.translation[i].astype(float),
        )
        d = np.abs(gt.radial_distance(te.points[i].astype(float)))
        assert np.median(d) < 0.1 * gt.scales.max()  # fitted GT for mesh objects: loose bound


def test_each_pair_carries_the_floor_its_object_rests_on(tmp_path):
    from rgbsq.sq import Superquadric

    cfg = DatasetConfig(n_train=0, n_test=12, pairs_per_shard=12, n_points=64, n_catalogue=30)
    generate(tmp_path, cfg, workers=1, progress=False)
    te = load_split(tmp_path, "test")
    assert te.floor.shape == (12, 4) and np.isfinite(te.floor).all()
    lowest = []
    for i in range(12):
        gt = Superquadric(
            te.scales[i].astype(float),
            te.shapes[i].astype(float),
            te.rotation[i].astype(float),
            te.translation[i].astype(float),
        )
        heights = gt.sample_surface(3000) @ te.floor[i, :3] + te.floor[i, 3]
        lowest.append(heights.min())
        assert heights.min() > -0.003  # nothing lies in the floor
        above = te.points[i] @ te.floor[i, :3] + te.floor[i, 3]
        assert above.min() > -0.003
    iso = ~te.clutter
    assert iso.any() and np.all(np.abs(np.asarray(lowest)[iso]) < 0.003)  # alone: on the floor


def test_shards_written_before_the_floor_load_with_an_unknown_floor(tmp_path):
    generate(tmp_path, CFG, workers=1, progress=False, max_shards=1)
    shard = sorted(tmp_path.glob("train/*.npz"))[0]
    with np.load(shard) as z:
        old = {k: z[k] for k in z.files if k != "floor"}
    np.savez(shard, **old)
    data = load_split(tmp_path, "train")
    assert data.floor.shape == (len(data), 4) and np.isnan(data.floor).all()
