"""The ground disc an imported model can stand on (render --ground)."""

from __future__ import annotations

import numpy as np

from relightviewer.scene import Material, Scene
from relightviewer.scene.procedural import ground_disc, quad


def test_the_disc_lies_under_the_model_facing_up():
    box = quad("box", (2, 1.5, 3), (4, 0, 0), (0, 3, 0), Material("m", "diffuse"))  # x 2..6, y 1.5..4.5
    scene = Scene("s", [box])
    g = ground_disc(scene, albedo=0.3)
    assert g.name == "ground" and not g.focus and g.material.albedo == (0.3, 0.3, 0.3)
    assert np.allclose(g.positions[:, 1], 1.5)  # at the model's lowest point
    centre = g.positions[0]
    assert np.allclose(centre[[0, 2]], [4.0, 3.0])  # below the middle of the bounds
    radius = np.linalg.norm(g.positions[:, [0, 2]] - centre[[0, 2]], axis=1).max()
    assert abs(radius - 2.5 * 0.5 * np.hypot(4.0, 0.0)) < 1e-5
    tri = g.positions[g.indices.astype(np.int64)].astype(np.float64)
    normal = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    assert (normal[:, 1] > 0).all()  # every triangle faces up, none degenerate
    area = 0.5 * normal[:, 1].sum()
    assert 0.97 * np.pi * radius**2 < area < np.pi * radius**2  # a 96-gon
    assert np.allclose(g.normals, [0, 1, 0])
