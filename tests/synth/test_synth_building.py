"""Building meshes: closed and outward, normals agree with windings, UVs in range, OBJ round trip;
textures: deterministic, in range, tiles where the layout says."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from relightviewer.errors import InputError
from relightviewer.synth.building import (
    BuildingSpec,
    Mesh,
    building_meshes,
    facade_layout,
    facades,
    floor_mesh,
    write_obj,
)
from relightviewer.synth.textures import (
    GLASS,
    SIDING,
    fbm_noise,
    ground_texture,
    handmade_wall_texture,
    roof_texture,
    srgb_decode,
    srgb_encode,
    wall_albedo,
)

SPEC = BuildingSpec()


@pytest.fixture(scope="module")
def meshes():
    return building_meshes(SPEC)


def _trimesh(m: Mesh) -> trimesh.Trimesh:
    t = trimesh.Trimesh(m.positions, m.faces, process=False)
    t.merge_vertices()
    return t


def test_shell_is_closed_outward_and_has_the_expected_volume(meshes):
    shell = Mesh.concatenate(
        [meshes["walls"], meshes["windows"], meshes["end_walls"], meshes["end_windows"], meshes["roof"],
         floor_mesh(SPEC)]
    )
    bodies = _trimesh(shell).split(only_watertight=False)
    sills = [b for b in bodies if b.volume < 1.0]
    (block,) = [b for b in bodies if b.volume >= 1.0]
    assert block.is_watertight and block.is_winding_consistent
    recesses = 0.0
    for lay in (facade_layout("long", SPEC), facade_layout("end", SPEC)):
        recesses += 2 * sum((o.s1 - o.s0) * (o.t1 - o.t0) * SPEC.reveal_depth for o in lay.openings)
    expected = SPEC.length * SPEC.depth * SPEC.height - recesses
    assert block.volume == pytest.approx(expected, rel=1e-9)  # > 0: normals point outward
    n_windows = 2 * sum(o.kind == "window" for lay in ("long", "end") for o in facade_layout(lay, SPEC).openings)
    assert len(sills) == n_windows
    box = (SPEC.window_width + 2 * SPEC.sill_overhang) * SPEC.sill_thickness * SPEC.sill_projection
    for s in sills:
        assert s.is_watertight and s.volume == pytest.approx(box, rel=1e-9)


@pytest.mark.parametrize("part", ["walls", "windows", "end_walls", "end_windows", "roof", "ground"])
def test_normals_agree_with_windings_and_uvs_in_range(meshes, part):
    m = meshes[part]
    p = m.positions[m.faces]
    face_n = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
    area = np.linalg.norm(face_n, axis=1)
    assert np.all(area > 1e-10), "degenerate triangles"
    face_n /= area[:, None]
    for k in range(3):
        assert np.all(np.einsum("ij,ij->i", face_n, m.normals[m.faces[:, k]]) > 0.999)
    assert m.uvs.min() >= 0.0 and m.uvs.max() <= 1.0
    np.testing.assert_allclose(np.linalg.norm(m.normals, axis=1), 1.0)


def test_building_stands_on_the_ground_centred(meshes):
    allpos = np.concatenate([meshes[k].positions for k in ("walls", "end_walls", "roof")])
    assert allpos[:, 1].min() == 0.0 and allpos[:, 1].max() == pytest.approx(SPEC.height)
    assert allpos[:, 0].min() == pytest.approx(-SPEC.length / 2 - SPEC.sill_projection)
    assert allpos[:, 2].max() == pytest.approx(SPEC.depth / 2 + SPEC.sill_projection)
    g = meshes["ground"].positions
    assert np.all(g[:, 1] == 0.0) and np.ptp(g[:, 0]) == SPEC.ground_size


def test_facades_face_outward_and_u_runs_left_to_right_seen_from_outside():
    for f in facades(SPEC):
        centre = f.to_world(f.layout.length / 2, f.layout.height / 2, 0.0)
        assert np.dot(centre[[0, 2]], f.normal[[0, 2]]) > 0
        np.testing.assert_allclose(np.cross(f.axis_s, [0.0, 1.0, 0.0]), f.normal)


def test_windows_of_each_facade_have_their_own_texture_space(meshes):
    # The glass panes of the south facade cover the same uv rectangles as the layout's openings.
    lay = facade_layout("long", SPEC)
    m = meshes["windows"]
    south = m.positions[:, 2] > 0
    uv = m.uvs[south]
    s = uv[:, 0] * lay.length
    t = uv[:, 1] * lay.height
    inside = np.zeros(len(s), bool)
    for o in lay.openings:
        inside |= (s >= o.s0 - 1e-9) & (s <= o.s1 + 1e-9) & (t >= o.t0 - 1e-9) & (t <= o.t1 + 1e-9)
    assert inside.all()
    # South: u grows with x; north: u grows with -x (left to right seen from outside).
    x = m.positions[:, 0]
    assert np.corrcoef(x[south], m.uvs[south, 0])[0, 1] > 0.999
    assert np.corrcoef(x[~south], m.uvs[~south, 0])[0, 1] < -0.999


def test_obj_round_trip_through_trimesh(tmp_path, meshes):
    path = tmp_path / "walls.obj"
    write_obj(path, meshes["walls"])
    loaded = trimesh.load(path, force="mesh", process=False)
    assert len(loaded.faces) == len(meshes["walls"].faces)
    assert loaded.visual.uv is not None and loaded.visual.uv.shape[1] == 2
    np.testing.assert_allclose(loaded.bounds, [meshes["walls"].positions.min(0), meshes["walls"].positions.max(0)],
                               atol=1e-6)


def test_bad_facade_kind():
    with pytest.raises(InputError, match="long"):
        facade_layout("side")


def test_srgb_round_trip():
    x = np.linspace(0, 1, 1001)
    np.testing.assert_allclose(srgb_decode(srgb_encode(x)), x, atol=1e-12)
    assert srgb_encode(0.5) == pytest.approx(0.7354, abs=1e-4)


def test_fbm_noise_is_normalised_and_seeded():
    a = fbm_noise((40, 70), np.random.default_rng(1))
    b = fbm_noise((40, 70), np.random.default_rng(1))
    c = fbm_noise((40, 70), np.random.default_rng(2))
    assert a.mean() == pytest.approx(0, abs=1e-12) and a.std() == pytest.approx(1)
    np.testing.assert_array_equal(a, b)
    assert not np.allclose(a, c)


def test_wall_textures_follow_the_layout():
    lay = facade_layout("long", SPEC)
    tex = handmade_wall_texture(lay, SPEC, 0.05)
    assert tex.shape == (252, 720, 3) and tex.dtype == np.float32
    # A pixel in the middle of a window pane's lower left quarter is glass; a bay's mid-gap is siding.
    o = next(o for o in lay.openings if o.kind == "window")
    col = int((o.s0 + 0.25 * (o.s1 - o.s0)) / 0.05)
    row = int((lay.height - (o.t0 + 0.25 * (o.t1 - o.t0))) / 0.05)
    assert np.mean(tex[row, col]) < 0.15
    np.testing.assert_allclose(tex[int((lay.height - 1.7) / 0.05), int(0.1 / 0.05)], SIDING, atol=1e-6)
    assert GLASS.max() < 0.1
    albedo = wall_albedo(lay, SPEC, 0.05, seed=8)
    assert albedo.min() >= 0.02 and albedo.max() <= 0.95
    np.testing.assert_array_equal(albedo, wall_albedo(lay, SPEC, 0.05, seed=8))
    ratio = albedo / np.maximum(tex, 1e-6)
    assert 0.7 < np.median(ratio) < 1.3 and np.std(ratio) > 0.02  # weathered, not a copy


def test_ground_and_roof_textures():
    g = ground_texture(SPEC, 128, seed=80)
    assert g.shape == (128, 128, 3) and g.dtype == np.float32 and 0 <= g.min() and g.max() <= 1
    centre = g[60:68, 60:68]
    assert np.allclose(centre, centre[0, 0])  # the building's footprint is uniform roof grey
    assert g[:, :, 1].mean() > g[:, :, 2].mean()  # mostly grass
    np.testing.assert_array_equal(g, ground_texture(SPEC, 128, seed=80))
    r = roof_texture(SPEC, 0.1)
    assert r.shape == (120, 360, 3)
    with pytest.raises(InputError):
        ground_texture(SPEC, 8)
