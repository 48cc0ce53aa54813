"""OBJ corners keep their own normal and UV where faces share a position (v/vt/vn)."""

from __future__ import annotations

import numpy as np

from relightviewer.scene import load_model

# two faces of a cube sharing the edge (1, 2): each corner names its face's normal and its own UV
OBJ = """v 0 0 0
v 1 0 0
v 1 1 0
v 0 1 0
v 1 0 -1
v 1 1 -1
vt 0 0
vt 1 0
vt 1 1
vt 0 1
vn 0 0 1
vn 1 0 0
f 1/1/1 2/2/1 3/3/1
f 1/1/1 3/3/1 4/4/1
f 2/1/2 5/2/2 6/3/2
f 2/1/2 6/3/2 3/4/2
"""


def test_shared_positions_keep_each_corners_normal_and_uv(tmp_path):
    path = tmp_path / "corner.obj"
    path.write_text(OBJ)
    part = load_model(path, size=None).parts[0]
    tri = part.indices.astype(np.int64)
    v = part.positions[tri].astype(np.float64)
    face = np.cross(v[:, 1] - v[:, 0], v[:, 2] - v[:, 0])
    face /= np.linalg.norm(face, axis=1, keepdims=True)
    np.testing.assert_allclose(part.normals[tri], np.repeat(face[:, None], 3, axis=1), atol=1e-6)
    assert len(part.positions) == 8  # the two shared positions appear once per face
    # the shared corner at (1, 0, 0) has UV (1, 0) in the front face and (0, 0) in the side face
    at = np.all(np.isclose(part.positions, part.positions[tri[0, 1]]), axis=1)
    assert sorted(map(tuple, np.round(part.uvs[at], 6))) == [(0.0, 0.0), (1.0, 0.0)]


def test_the_projects_own_obj_reads_like_trimesh_and_without_it(tmp_path):
    import subprocess
    import sys

    from relightviewer.scene import loading
    from relightviewer.scene.procedural import procedural_scene
    from relightviewer.scene.saving import write_obj

    part = procedural_scene().parts[0]
    path = tmp_path / "walls.obj"
    write_obj(path, part)
    fast = loading._read_simple_obj(path)[0]
    slow = loading._trimesh_parts(path, loading._read_trimesh(path))[0]

    def corners(p):
        c = np.concatenate([p.positions, p.normals, p.uvs], axis=1)[p.indices.astype(np.int64)]
        c = c.reshape(len(p.indices), -1)
        return sorted(map(tuple, c.tolist()))

    assert corners(fast) == corners(slow) and fast.material == slow.material and fast.name == slow.name
    (tmp_path / "mtl.obj").write_text("mtllib x.mtl\n" + path.read_text())
    assert loading._read_simple_obj(tmp_path / "mtl.obj") is None  # not the dialect: trimesh reads it
    code = "import sys; from relightviewer.scene import default_scene; default_scene(); print('trimesh' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.stdout.strip() == "False", out.stderr  # the default scene starts without trimesh (~1.7 s)
