"""Placement of the synthetic clutter (rgbsq.fitting.dataset_synth.random_scene): stacked
objects overlap nothing and rest on the floor or on another object; the overlapping placement
(the committed checkpoints' data) is kept, and datasets written before the choice existed are
read as overlapping."""

import json

import numpy as np
import pytest

from rgbsq.errors import ConfigError
from rgbsq.fitting import dataset_synth as ds
from rgbsq.fitting.dataset import DatasetConfig, generate
from rgbsq.sq import Superquadric
from rgbsq.sq.sampling import sample_surface_local

CATALOGUE = ds.make_catalogue(60, seed=1234)


def _sqs(objects, dz=None):
    out = []
    for k, o in enumerate(objects):
        t = o.T_world_sq[:3, 3].copy()
        if dz is not None and dz[0] == k:
            t[2] += dz[1]
        out.append(
            Superquadric(
                scales=o.scales, shapes=o.shapes, rotation=o.T_world_sq[:3, :3], translation=t
            )
        )
    return out


def _surface(sq: Superquadric, n: int = 1200) -> np.ndarray:
    return sq.to_parent(sample_surface_local(sq.scales, sq.shapes, n))


def _scenes(placement: str, n_scenes: int = 6, n_objects: int = 7):
    rng = np.random.default_rng(11)
    return [
        ds.random_scene(rng, CATALOGUE, np.arange(60), n_objects, placement)
        for _ in range(n_scenes)
    ]


def test_stacked_objects_overlap_nothing_and_rest_on_something():
    for objects in _scenes("stacked"):
        sqs = _sqs(objects)
        shares = ds.surface_inside_shares(sqs, 1200)
        for k, sq in enumerate(sqs):
            assert shares[k] < 0.005
            low = _surface(sq)[:, 2].min()
            assert low > -1e-3  # nothing below the floor
            if low < 2e-3:
                continue  # on the floor
            # held by an object below: lowered by two stacking steps it would overlap one
            lowered = _sqs(objects, dz=(k, -2 * ds.STACK_STEP_M))
            sunk = ds.surface_inside_shares(lowered, 1200)[k]
            assert sunk > 0.0, f"object {k} floats {low * 1e3:.1f} mm up"


def test_overlapping_placement_interpenetrates_and_draws_the_same_poses():
    stacked, overlapping = _scenes("stacked"), _scenes("overlapping")
    shares = []
    for a_scene, b_scene in zip(stacked, overlapping, strict=True):
        for a, b in zip(a_scene, b_scene, strict=True):
            assert a.object_id == b.object_id
            assert np.allclose(a.T_world_sq[:3, :3], b.T_world_sq[:3, :3])
            assert np.allclose(a.T_world_sq[:2, 3], b.T_world_sq[:2, 3])
        sqs = _sqs(b_scene)
        shares += ds.surface_inside_shares(sqs).tolist()
    assert max(shares) > 0.1  # the old placement lets objects sink into each other


def test_single_object_rests_on_the_floor():
    (obj,) = ds.random_scene(np.random.default_rng(3), CATALOGUE, np.arange(60), 1)
    low = _surface(_sqs([obj])[0])[:, 2].min()
    assert abs(low) < 1e-3


def test_placement_is_validated():
    with pytest.raises(ConfigError, match="placement"):
        DatasetConfig(placement="floating")
    with pytest.raises(ConfigError, match="placement"):
        ds.random_scene(np.random.default_rng(0), CATALOGUE, np.arange(60), 3, "floating")


def test_dataset_written_before_the_placement_option_reads_as_overlapping(tmp_path):
    cfg = DatasetConfig(
        n_train=4,
        n_test=2,
        pairs_per_shard=4,
        n_points=32,
        n_catalogue=20,
        n_views=1,
        clutter_objects=(2, 3),
        placement="overlapping",
    )
    generate(tmp_path, cfg, workers=1, progress=False, max_shards=1)
    man = tmp_path / "manifest.json"
    manifest = json.loads(man.read_text())
    del manifest["config"]["placement"]  # as the manifests of older datasets are
    man.write_text(json.dumps(manifest))
    generate(tmp_path, cfg, workers=1, progress=False, max_shards=0)  # the same data: accepted
    stacked = DatasetConfig(**{**cfg.__dict__, "placement": "stacked"})
    with pytest.raises(ConfigError, match="overlapping"):
        generate(tmp_path, stacked, workers=1, progress=False, max_shards=0)
