"""Depth alignment to the bin, rim, walls and table on rendered cell frames (mono vs ideal)."""

from __future__ import annotations

import numpy as np
import pytest

from rgbsq.perception.depth_alignment import (
    FIXTURES,
    AlignmentConfig,
    DepthAlignmentError,
    align_depth_to_bin,
    fixture_depth,
)
from rgbsq.perception.errors import PerceptionInputError
from rgbsq.perception.pipeline import PerceptionPipeline

SEEDS = (0, 3, 4)


@pytest.fixture(scope="module")
def frames():
    """(mono frame, ideal depth) per seed, from one robot-less cell."""
    from rgbsq.perception.sim_frames import cell_frames
    from rgbsq.sim.cell import Cell
    from rgbsq.sim.config import CellConfig

    cell = Cell(CellConfig(robot="off"))
    try:
        mono = list(cell_frames(SEEDS, n_objects=15, depth_model="mono", cell=cell))
        ideal = list(cell_frames(SEEDS, n_objects=15, depth_model="ideal", cell=cell))
    finally:
        cell.close()
    return [(m, i.depth) for m, i in zip(mono, ideal, strict=True)]


def _align(frame, depth, **kwargs):
    return align_depth_to_bin(
        depth, frame.intrinsics, frame.T_world_camera, frame.bin_geometry, **kwargs
    )


def test_fixture_depth_matches_the_rendered_bin_and_table(frames):
    frame, ideal = frames[0]
    K = frame.intrinsics
    vv, uu = np.mgrid[0 : K.height, 0 : K.width].astype(float)
    z, label = fixture_depth(uu, vv, K, frame.T_world_camera, frame.bin_geometry)
    z, label = z.reshape(ideal.shape), label.reshape(ideal.shape)
    background = frame.segmentation == 0
    for name in ("floor", "inner_wall", "rim", "table"):
        seen = background & (label == FIXTURES.index(name))
        assert seen.sum() > 1000, name
        # exact up to the ray caster's float error (the rim's 1 cm width is the sim's wall)
        assert np.percentile(np.abs(z - ideal)[seen], 99) < 1e-4, name
    # objects are nearer than the fixture behind them
    obj = frame.segmentation > 0
    assert np.median((z - ideal)[obj]) > 0.01


@pytest.mark.parametrize("k", range(len(SEEDS)))
def test_alignment_removes_the_mono_scale_shift_and_warp_on_objects(frames, k):
    frame, ideal = frames[k]
    obj = frame.segmentation > 0
    before = np.median(np.abs(frame.depth - ideal)[obj])
    res = _align(frame, frame.depth)
    after = np.median(np.abs(res.depth - ideal)[obj])
    assert after < 0.003, (before, after)
    assert after < before / 3, (before, after)
    assert res.rms_after < res.rms_before
    assert res.n_inliers > 0.5 * res.n_candidates
    assert np.isnan(res.depth).sum() == np.isnan(frame.depth).sum()


def test_alignment_leaves_ideal_depth_unchanged(frames):
    for frame, ideal in frames:
        res = _align(frame, ideal)
        obj = frame.segmentation > 0
        assert np.max(np.abs(res.depth - ideal)[obj]) < 0.001
        assert abs(res.shift) < 0.001 and abs(res.median_scale - 1.0) < 0.002


def test_scale_and_shift_only_is_worse_than_the_field(frames):
    frame, ideal = frames[0]
    obj = frame.segmentation > 0
    glob = _align(frame, frame.depth, config=AlignmentConfig(grid=(1, 1)))
    full = _align(frame, frame.depth)
    err = [np.median(np.abs(r.depth - ideal)[obj]) for r in (glob, full)]
    assert np.ptp(glob.field) < 1e-5  # one control point: a constant scale
    assert err[1] < err[0] / 2, err


def test_refuses_all_nan_depth(frames):
    frame, ideal = frames[0]
    with pytest.raises(DepthAlignmentError, match="usable fixture pixels"):
        _align(frame, np.full_like(ideal, np.nan))


def test_refuses_when_no_fixture_is_in_view(frames):
    frame, ideal = frames[0]
    T_up = frame.T_world_camera.copy()
    T_up[:3, :3] = T_up[:3, :3] @ np.diag([1.0, -1.0, -1.0])  # looking at the sky
    with pytest.raises(DepthAlignmentError, match="usable fixture pixels"):
        align_depth_to_bin(ideal, frame.intrinsics, T_up, frame.bin_geometry)


def test_refuses_a_view_of_the_table_alone_as_degenerate(frames):
    frame, ideal = frames[0]
    T_aside = frame.T_world_camera.copy()
    T_aside[0, 3] += 2.0  # the same downward view 2 m aside: table only, one depth
    K = frame.intrinsics
    vv, uu = np.mgrid[0 : K.height, 0 : K.width].astype(float)
    z, _ = fixture_depth(uu, vv, K, T_aside, frame.bin_geometry)
    depth = (1.03 * z.reshape(ideal.shape)).astype(np.float32)
    with pytest.raises(DepthAlignmentError, match="degenerate"):
        align_depth_to_bin(depth, K, T_aside, frame.bin_geometry)
    # without the table nothing is seen at all
    with pytest.raises(DepthAlignmentError, match="usable fixture pixels"):
        align_depth_to_bin(depth, K, T_aside, frame.bin_geometry, table_z=None)


def test_refuses_depth_of_the_wrong_shape(frames):
    frame, ideal = frames[0]
    with pytest.raises(PerceptionInputError, match="match the intrinsics"):
        _align(frame, ideal[:-1])


def test_pipeline_aligns_and_falls_back_with_a_warning(frames, caplog):
    frame, ideal = frames[1]
    pipe = PerceptionPipeline.from_names(
        "sensor", "ground_truth", bin_geometry=frame.bin_geometry, depth_alignment="bin"
    )
    out = pipe.process(
        frame.rgb, frame.intrinsics, frame.T_world_camera, frame.depth, frame.segmentation
    )
    assert "depth_alignment" in out.timings_s and out.alignment is not None
    assert out.alignment_warning == ""
    obj = frame.segmentation > 0
    assert np.median(np.abs(out.depth - ideal)[obj]) < 0.003
    # a pose that sees no fixture: warning, the unaligned depth is kept
    T_up = frame.T_world_camera.copy()
    T_up[:3, :3] = T_up[:3, :3] @ np.diag([1.0, -1.0, -1.0])
    with caplog.at_level("WARNING"):
        out = pipe.process(frame.rgb, frame.intrinsics, T_up, frame.depth, frame.segmentation)
    assert out.alignment is None and "refused" in out.alignment_warning
    assert "refused" in caplog.text
    np.testing.assert_array_equal(out.depth, frame.depth)
    with pytest.raises(PerceptionInputError, match="depth_alignment"):
        PerceptionPipeline.from_names("sensor", "geometric", depth_alignment="yes")
    with pytest.raises(PerceptionInputError, match="bin_geometry"):
        PerceptionPipeline.from_names("sensor", "geometric", depth_alignment="bin")


def test_a_grid_the_fixtures_cannot_support_falls_back_to_scale_and_shift(frames):
    frame, ideal = frames[0]
    # 32 x 32 control points, unpenalised: those under the objects see no pixel
    res = _align(frame, frame.depth, config=AlignmentConfig(grid=(32, 32), smoothing=0.0))
    assert res.model == "global" and np.ptp(res.field) < 1e-5
    assert _align(frame, frame.depth).model == "field"
    obj = frame.segmentation > 0
    before = np.median(np.abs(frame.depth - ideal)[obj])
    assert np.median(np.abs(res.depth - ideal)[obj]) < before


def _covered(frame, keep):
    """The frame's estimate with everything outside ``keep`` (H, W) bool covered by something
    15 cm in front of the camera (an arm passing under it)."""
    depth = frame.depth.copy()
    depth[~keep] = 0.15
    return depth


def _pixels(frame):
    K = frame.intrinsics
    return np.mgrid[0 : K.height, 0 : K.width]


def test_something_near_the_camera_over_most_fixtures_does_not_move_the_scale(frames):
    """Over half of the fixture pixels covered: the start (median depth ratio) comes from the
    pixels whose ratio is a plausible correction, so the fit still finds the fixtures."""
    frame, ideal = frames[0]
    _, uu = _pixels(frame)
    for keep in (uu >= 256, uu <= 320):  # the left 40 %, the right half covered
        res = _align(frame, _covered(frame, keep))
        seen = (frame.segmentation > 0) & keep
        assert res.model == "field"
        assert np.median(np.abs(res.depth - ideal)[seen]) < 0.002
        assert np.median(np.abs(frame.depth - ideal)[seen]) > 0.004  # the mono error


def test_a_field_that_runs_off_under_a_cover_falls_back_to_scale_and_shift(frames):
    """Only a corner of the image sees fixtures: the field's other control points have nothing
    to hold them, so the fit keeps the image's scale and shift."""
    frame, ideal = frames[1]
    vv, uu = _pixels(frame)
    keep = (uu > 390) & (vv < 200)
    res = _align(frame, _covered(frame, keep))
    assert res.model == "global" and np.ptp(res.field) < 1e-5
    before = np.median(np.abs(frame.depth - ideal)[keep])
    assert np.median(np.abs(res.depth - ideal)[keep]) < before / 5
