"""Arm surface points from the analytic kinematics against the simulator's posed robot meshes."""

import numpy as np
import pytest
from scipy.spatial import cKDTree

from rgbsq.robot import Q_HOME
from rgbsq.robot.surface import arm_surface_points


def test_shapes_and_spacing():
    one = arm_surface_points(Q_HOME)
    many = arm_surface_points(np.stack([Q_HOME, Q_HOME + 0.3]))
    assert one.ndim == 2 and one.shape[1] == 3 and many.shape == (2, *one.shape)
    assert np.allclose(many[0], one)
    coarse = arm_surface_points(Q_HOME, spacing=0.04)
    assert len(coarse) < len(one)


def test_points_cover_the_simulated_robot_at_random_joints():
    """Every vertex of the robot PyBullet renders (its URDF visuals, posed by the simulator's
    own kinematics) lies within 1.2 cm of a point: the analytic frames place the same shapes."""
    pytest.importorskip("pybullet")
    from rgbsq.sim import bodies
    from rgbsq.sim.cell import Cell
    from rgbsq.sim.config import CellConfig

    cell = Cell(CellConfig())
    if cell.robot is None:
        pytest.skip("the simulated cell has no arm")
    try:
        rng = np.random.default_rng(0)
        T_world_base = np.asarray(cell.config.T_world_base, dtype=float)
        for q in rng.uniform(-2.5, 2.5, (4, 6)):
            cell.robot.reset_joints(q)
            vertices = np.concatenate(
                [
                    V @ T[:3, :3].T + T[:3, 3]
                    for link, V, _F in cell._robot_links
                    for T in [bodies.link_T_world(cell.p, cell.client, cell._robot_body, link)]
                ]
            )
            points = arm_surface_points(q) @ T_world_base[:3, :3].T + T_world_base[:3, 3]
            gap, _ = cKDTree(points).query(vertices)
            assert gap.max() < 0.012, (q, gap.max())
    finally:
        cell.close()
