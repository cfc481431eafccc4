"""Object sets: built-in catalogue, random_urdfs, and a user directory of OBJ/URDF files."""

import numpy as np
import pytest

from rgbsq.sim.cell import Cell
from rgbsq.sim.config import CellConfig
from rgbsq.sim.objects import get_object_set

CUBE_OBJ = """o cube
v 0 0 0
v 0.04 0 0
v 0.04 0.03 0
v 0 0.03 0
v 0 0 0.02
v 0.04 0 0.02
v 0.04 0.03 0.02
v 0 0.03 0.02
f 1 4 3 2
f 5 6 7 8
f 1 2 6 5
f 2 3 7 6
f 3 4 8 7
f 4 1 5 8
"""

URDF = """<robot name="blk"><link name="l">
 <inertial><mass value="0.05"/><inertia ixx="1e-5" ixy="0" ixz="0" iyy="1e-5" iyz="0" izz="1e-5"/>
 </inertial>
 <visual><origin xyz="0 0 0.01"/><geometry><box size="0.05 0.04 0.02"/></geometry></visual>
 <collision><origin xyz="0 0 0.01"/><geometry><box size="0.05 0.04 0.02"/></geometry></collision>
</link></robot>
"""


def test_builtin_catalogue_is_graspable_and_exact_sqs_match_meshes():
    specs = list(get_object_set("builtin"))
    assert len(specs) >= 20
    kinds = " ".join(s.name for s in specs)
    for word in ("box", "can", "ball", "ellipsoid", "bottle", "cup", "bracket"):
        assert word in kinds
    sq_mod = pytest.importorskip("rgbsq.sq")
    for s in specs:
        assert np.sort(s.extents)[0] <= 0.075, s.name  # fits the 85 mm stroke one way
        assert 0.005 < s.mass < 1.0, (s.name, s.mass)
        if s.exact_sq is not None:
            sq = s.gt_superquadric
            assert isinstance(sq, sq_mod.Superquadric)
            assert np.abs(sq.implicit(s.vertices)).max() < 1e-3, s.name


def test_user_directory_obj_and_urdf(tmp_path, monkeypatch):
    monkeypatch.setenv("RGBSQ_CACHE_DIR", str(tmp_path / "cache"))
    d = tmp_path / "objs"
    d.mkdir()
    (d / "block.obj").write_text(CUBE_OBJ)
    (d / "blk.urdf").write_text(URDF)
    objs = get_object_set(str(d))
    assert sorted(objs.names) == ["objs/blk", "objs/block"]
    block = next(s for s in objs if s.name == "objs/block")
    assert block.mass == pytest.approx(500.0 * 0.04 * 0.03 * 0.02, rel=1e-6)
    np.testing.assert_allclose(block.centre_of_mass, [0.02, 0.015, 0.01], atol=1e-9)
    assert block.collision_file and "vhacd" in block.collision_file
    with Cell(CellConfig(robot="off")) as cell:
        scene = cell.reset_scene(0, objs, 4)
        assert len(scene.instances) == 4
        assert all(cell.in_bin(i.id) for i in scene.instances)
        f = cell.render()
        assert set(np.unique(f.segmentation[f.segmentation > 0])) <= {1, 2, 3, 4}
        assert (f.segmentation > 0).sum() > 1000


def test_random_urdfs_set():
    objs = get_object_set("random_urdfs")
    assert len(objs) == 1000
    s = objs[123]
    assert s.name == "random_urdfs/123" and s.urdf_path.endswith("123.urdf")
    assert s.vertices.shape[1] == 3 and 0.01 < s.extents.max() < 0.2


def test_collision_parts_stay_inside_the_drawn_object():
    """A collision hull that sticks out of the rendered mesh makes the gripper stall on air."""
    for s in get_object_set("builtin"):
        if not s.collision_parts:
            continue
        centre_xy = (s.vertices[:, :2].max(axis=0) + s.vertices[:, :2].min(axis=0)) / 2.0
        drawn_radius = np.linalg.norm(s.vertices[:, :2] - centre_xy, axis=1).max()
        for part in s.collision_parts:
            radius = np.linalg.norm(part[:, :2] - centre_xy, axis=1).max()
            assert radius <= drawn_radius + 5e-4, (s.name, radius, drawn_radius)
            assert part[:, 2].min() >= s.vertices[:, 2].min() - 5e-4, s.name
            assert part[:, 2].max() <= s.vertices[:, 2].max() + 5e-4, s.name
