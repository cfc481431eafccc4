"""Tests of the SQ metrics (mCD, mTE, mRE) and the symmetry handling behind mRE."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, seed, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from rgbsq.metrics import chamfer_distance, mcd_mm2, mean_errors, mre_deg, mte_mm, sq_errors
from rgbsq.sq import Superquadric, canonicalize, continuous_symmetry_axis, symmetry_rotations


def naive_chamfer(a: np.ndarray, b: np.ndarray) -> float:
    ab = [min(float(np.sum((p - q) ** 2)) for q in b) for p in a]
    ba = [min(float(np.sum((q - p) ** 2)) for p in a) for q in b]
    return sum(ab) / len(ab) + sum(ba) / len(ba)


def test_chamfer_matches_naive_loop() -> None:
    rng = np.random.default_rng(0)
    a, b = rng.normal(size=(60, 3)), rng.normal(size=(45, 3)) + 0.3
    assert chamfer_distance(a, b) == pytest.approx(naive_chamfer(a, b), rel=1e-12)


scales_st = st.tuples(*[st.floats(0.005, 0.5)] * 3)
shapes_st = st.tuples(st.floats(0.1, 2.0), st.floats(0.1, 2.0))
quat_st = st.tuples(*[st.floats(-1, 1)] * 4).filter(lambda q: np.linalg.norm(q) > 0.1)


def _sq(scales, shapes, quat, t=(0.0, 0.0, 0.5)) -> Superquadric:
    return Superquadric(scales, shapes, Rotation.from_quat(quat).as_matrix(), t)


@seed(1234)
@settings(max_examples=40, deadline=None)
@given(scales_st, shapes_st, quat_st, st.data())
def test_mre_invariant_under_symmetry_group(scales, shapes, quat, data) -> None:
    sq = _sq(scales, shapes, quat)
    group = symmetry_rotations(sq)
    g = group[data.draw(st.integers(0, len(group) - 1))]
    other = sq.replace(rotation=sq.rotation @ g)
    assert mre_deg(sq, other) == pytest.approx(0.0, abs=1e-5)
    # the exact a1 <-> a2 reparametrisation is the same surface
    rz = Rotation.from_euler("z", 90, degrees=True).as_matrix()
    swapped = sq.replace(scales=[scales[1], scales[0], scales[2]], rotation=sq.rotation @ rz)
    assert mre_deg(sq, swapped) == pytest.approx(0.0, abs=1e-5)
    assert canonicalize(swapped).allclose(canonicalize(sq), atol=1e-9) or mre_deg(
        canonicalize(swapped), canonicalize(sq)
    ) == pytest.approx(0.0, abs=1e-5)


@seed(99)
@settings(max_examples=25, deadline=None)
@given(scales_st, shapes_st, quat_st, quat_st)
def test_metrics_symmetric_and_zero_for_identical(scales, shapes, q1, q2) -> None:
    a = _sq(scales, shapes, q1)
    b = _sq(scales[::-1], shapes[::-1], q2, t=(0.01, 0.0, 0.52))
    assert mcd_mm2(a, a) == 0.0 and mte_mm(a, a) == 0.0
    assert mre_deg(a, a) == pytest.approx(0.0, abs=1e-5)
    assert mcd_mm2(a, b) == pytest.approx(mcd_mm2(b, a), rel=1e-12)
    assert mre_deg(a, b) == pytest.approx(mre_deg(b, a), abs=1e-6)
    assert 0.0 <= mre_deg(a, b) <= 180.0
    assert mte_mm(a, b) == pytest.approx(np.hypot(10.0, 20.0))


def test_mre_values_on_known_rotations() -> None:
    box = Superquadric([0.05, 0.03, 0.02], [0.2, 0.2], np.eye(3), [0, 0, 0])
    for deg in (3.0, 20.0, 40.0):
        r = Rotation.from_euler("x", deg, degrees=True).as_matrix()
        assert mre_deg(box, box.replace(rotation=r)) == pytest.approx(deg, abs=1e-6)
    # a half turn about z is a symmetry of every SQ
    assert mre_deg(box, box.replace(rotation=np.diag([-1.0, -1.0, 1.0]))) == pytest.approx(0.0)
    # generic box: a quarter turn about z is not
    rz = Rotation.from_euler("z", 90, degrees=True).as_matrix()
    assert mre_deg(box, box.replace(rotation=rz)) == pytest.approx(90.0)


def test_cylinder_and_sphere() -> None:
    cyl = Superquadric([0.03, 0.03, 0.08], [0.2, 1.0], np.eye(3), [0, 0, 0])
    assert continuous_symmetry_axis(cyl) == "z"
    spun = cyl.replace(rotation=Rotation.from_euler("z", 33, degrees=True).as_matrix())
    assert mre_deg(cyl, spun) == pytest.approx(0.0, abs=1e-6)
    tilted = cyl.replace(rotation=Rotation.from_euler("zy", [33, 12], degrees=True).as_matrix())
    assert mre_deg(cyl, tilted) == pytest.approx(12.0, abs=1e-6)
    sphere = Superquadric([0.04] * 3, [1.0, 1.0], np.eye(3), [0, 0, 0])
    assert continuous_symmetry_axis(sphere) == "all"
    r = Rotation.from_euler("xyz", [10, 50, 70], degrees=True).as_matrix()
    assert mre_deg(sphere, sphere.replace(rotation=r)) == 0.0
    cube = Superquadric([0.03] * 3, [0.2, 0.2], np.eye(3), [0, 0, 0])
    assert len(symmetry_rotations(cube)) == 24


def test_mcd_units_and_aggregation() -> None:
    a = Superquadric([0.03, 0.03, 0.03], [1.0, 1.0], np.eye(3), [0, 0, 0])
    b = a.replace(translation=[0.002, 0.0, 0.0])  # 2 mm shift -> mCD of order 2 * (2 mm)^2
    assert 2.0 < mcd_mm2(a, b) < 8.5
    e = sq_errors(b, a)
    assert e.mte_mm == pytest.approx(2.0)
    m = mean_errors([e, sq_errors(a, a)])
    assert m.mte_mm == pytest.approx(1.0) and m.to_dict()["mre_deg"] == pytest.approx(0.0)


def test_relabelled_parametrisation_of_the_same_surface_has_no_rotation_error() -> None:
    # a rounded plate as `rgbsq eval fit` fitted it: the truth labels its thin axis z, the fit
    # y, with other exponents; both describe nearly the same surface
    gt = Superquadric([0.0494, 0.0935, 0.0136], [1.72, 1.28], np.eye(3), [0, 0, 0])
    R_fit = np.array([[-1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, 1.0, 0.0]])  # x=-x, y=z, z=y
    fit = Superquadric([0.0546, 0.0126, 0.0941], [1.52, 1.84], R_fit, [0, 0, 0])
    assert mcd_mm2(fit, gt) < 10.0
    assert mre_deg(fit, gt, near_equivalent=False) > 60.0
    assert mre_deg(fit, gt) < 5.0
    assert mre_deg(gt, fit) < 5.0
    # the same relabelling of a surface it does not fit (a square section turned round) is
    # still a rotation error
    cyl = Superquadric([0.05, 0.03, 0.02], [0.1, 1.0], np.eye(3), [0, 0, 0])
    other = Superquadric([0.05, 0.02, 0.03], [0.1, 1.0], R_fit, [0, 0, 0])
    assert mre_deg(other, cyl) > 45.0


def test_rhombus_section_fitted_as_a_turned_square_has_no_rotation_error() -> None:
    # a cross-section near a rhombus (ε2 = 1.76) and a rounded square (ε2 = 0.34) turned 45°
    # about z are nearly the same surface (`rgbsq eval fit`, an unseen isolated object)
    gt = Superquadric([0.0192, 0.0221, 0.0134], [0.78, 1.76], np.eye(3), [0, 0, 0])
    turned = Rotation.from_euler("z", 45, degrees=True).as_matrix()
    fit = Superquadric([0.0165, 0.0168, 0.0129], [0.76, 0.34], turned, [0, 0, 0])
    assert mcd_mm2(fit, gt) < 10.0
    assert mre_deg(fit, gt, near_equivalent=False) > 30.0
    assert mre_deg(fit, gt) < 5.0
    # a box is no rhombus: the same turn stays a 45° error
    box = Superquadric([0.03, 0.02, 0.01], [0.2, 0.2], np.eye(3), [0, 0, 0])
    assert mre_deg(box.replace(rotation=turned), box) == pytest.approx(45.0, abs=1e-6)
