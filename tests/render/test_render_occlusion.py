"""The model's occlusion of its environment on the GPU (OCCLUSION variant): the frame against the
analytic view factor of a wall over the ground, and nothing recomputed when only the light changes."""

from __future__ import annotations

import math

import numpy as np
import pytest

from relightviewer.lighting.occlusion import compute_occlusion
from relightviewer.render import OrbitCamera, RenderSettings
from relightviewer.scene import Material, Scene
from relightviewer.scene.procedural import quad

pytestmark = pytest.mark.gl

ALBEDO = (0.5, 0.5, 0.5)
HEIGHT = 4.0


def _scene():
    m = Material("grey", "diffuse", albedo=ALBEDO)
    ground = quad("ground", (-20, 0, 8), (40, 0, 0), (0, 0, -8), m)  # y = 0, z in [0, 8]
    wall = quad("wall", (-20, 0, 0), (40, 0, 0), (0, HEIGHT, 0), m)  # z = 0, facing +z
    return Scene("wall", [ground, wall])


def _project(cam: OrbitCamera, p, w: int, h: int) -> tuple[int, int]:
    clip = cam.view_projection(w / h).astype(np.float64) @ np.append(np.asarray(p, np.float64), 1.0)
    ndc = clip[:2] / clip[3]
    return int((1.0 - (ndc[1] * 0.5 + 0.5)) * h), int((ndc[0] * 0.5 + 0.5) * w)


@pytest.mark.slow  # 1.0-2.2 s on the 2-core VM (2026-12-21)
def test_ground_by_a_wall_is_darkened_by_the_view_factor(view):
    scene = _scene()
    view.set_scene(scene)
    view.lighting.set_probe("white", np.ones((32, 64, 3), np.float32))  # L = 1: E = π open
    occ = compute_occlusion(scene.parts, max_edge=0.5)
    assert view.set_occlusion(occ)
    w = h = 200
    cam = OrbitCamera(azimuth=0.0, elevation=89.9, distance=22.0, target=(0, 0, 4), fov_y=30.0, max_elevation=89.9)
    view.render(cam, RenderSettings(), w, h)
    on = view.read_hdr().astype(np.float64)
    view.render(cam, RenderSettings(occlusion=False), w, h)
    off = view.read_hdr().astype(np.float64)
    rho = ALBEDO[0]
    for d in (0.5, 1.0, 2.0, 4.0, 6.0):
        px = _project(cam, (0.3, 0.0, d), w, h)
        np.testing.assert_allclose(off[px], rho, rtol=2e-3)  # unoccluded: ρ·E/π = ρ
        view_factor = 0.5 * (1.0 - d / math.hypot(d, HEIGHT))
        np.testing.assert_allclose(on[px] / off[px], 1.0 - view_factor, atol=0.02)


def test_the_occlusion_stays_when_only_the_light_changes(view, smooth_probe):
    scene = _scene()
    view.set_scene(scene)
    occ = compute_occlusion(scene.parts, samples=16, max_edge=2.0)
    view.set_occlusion(occ)
    parts = list(view.renderer._parts)
    cam = OrbitCamera(azimuth=20.0, elevation=40.0, distance=30.0, target=(0, 0, 4))
    for settings in (RenderSettings(), RenderSettings(env_yaw=90.0)):
        for name, probe in (("white", np.ones((16, 32, 3), np.float32)), ("smooth", smooth_probe)):
            view.lighting.set_probe(name, probe)
            view.render(cam, settings, 32, 32)
    assert view.renderer._parts == parts  # no part uploaded again
    assert view.set_occlusion(occ) and view.renderer._parts == parts
    other = compute_occlusion([quad("q", (0, 0, 0), (1, 0, 0), (0, 1, 0), Material("m", "diffuse"))], samples=4)
    assert not view.set_occlusion(other)  # another mesh's occlusion does not apply
    assert view.renderer.occlusion_key is None


def test_the_renderers_open_shares_are_the_numpy_reference():
    from relightviewer.lighting.occlusion import OpenShares, direction_levels, occlusion_factor

    scene = _scene()
    rng = np.random.default_rng(5)
    for levels in (0, 2):
        occ = compute_occlusion(scene.parts, samples=64, max_edge=2.0, levels=levels)
        for t in occ.parts.values():
            radiance = rng.random((direction_levels(t.rays, t.levels).fine, 3)) ** 3 * [1.0, 0.5, 2.0]
            got = OpenShares(t)(radiance)
            n = t.normals.astype(np.float64)
            for side, sign in ((0, 1.0), (1, -1.0)):
                ref = occlusion_factor(radiance, t.visibility, sign * n, t.refined, t.levels)
                np.testing.assert_allclose(got[:, side], ref, atol=2e-5)
            assert 0.0 <= got.min() and got.max() <= 1.0
            assert (got < 0.999).any()  # the wall and the ground do shade each other
        assert levels == 0 or any(len(t.refined) for t in occ.parts.values())


def test_the_refined_occlusion_is_swapped_in_with_the_share_tables_built_before(view):
    # the viewer's second occlusion job: the same meshes refined, its OpenShares made in the
    # worker (with_shares); the parts are uploaded again and the frame only evaluates them
    from relightviewer.lighting.occlusion import OpenShares, with_shares

    scene = _scene()
    view.set_scene(scene)
    view.lighting.set_probe("white", np.ones((16, 32, 3), np.float32))
    coarse = compute_occlusion(scene.parts, samples=64, max_edge=2.0)
    fine = with_shares(compute_occlusion(scene.parts, samples=64, max_edge=2.0, levels=2))
    assert not coarse.shares and set(fine.shares) == {"ground", "wall"}
    assert view.set_occlusion(coarse)
    key = view.renderer.occlusion_key
    cam = OrbitCamera(azimuth=20.0, elevation=40.0, distance=30.0, target=(0, 0, 4))
    view.render(cam, RenderSettings(), 16, 16)
    assert view.set_occlusion(fine) and view.renderer.occlusion_key == key + "-L2"
    assert all(gp.shares is fine.shares[gp.part.name] for gp in view.renderer._parts)
    parts = list(view.renderer._parts)
    view.render(cam, RenderSettings(), 16, 16)
    assert view.renderer._parts == parts and all(gp.shares is fine.shares[gp.part.name] for gp in parts)
    assert all(isinstance(gp.shares, OpenShares) and gp.share_key for gp in parts)  # evaluated, not rebuilt
    assert view.set_occlusion(fine) and view.renderer._parts == parts  # the same again: nothing uploaded


def test_render_occlusion_levels_option_sets_what_is_computed_and_refuses_bad_input(monkeypatch, capsys, tmp_path):
    import relightviewer.commands.render as render_cmd
    import relightviewer.lighting.occlusion as occlusion
    from relightviewer.cli import main

    seen = []
    monkeypatch.setattr(render_cmd, "_run", lambda args, levels: seen.append(levels) or 0)
    monkeypatch.delenv(occlusion.LEVELS_ENV_VAR, raising=False)  # the suite's conftest sets it to 0
    before = occlusion.OCCLUSION_LEVELS
    out = str(tmp_path / "x.png")
    assert main(["render", "-q", "-o", out]) == 0 and main(["render", "-q", "-o", out, "--occlusion-levels", "0"]) == 0
    assert seen == [render_cmd.OCCLUSION_LEVELS_DEFAULT, 0] and occlusion.OCCLUSION_LEVELS == before  # not touched
    monkeypatch.setenv(occlusion.LEVELS_ENV_VAR, "0")  # the environment's default; the option still wins
    assert main(["render", "-q", "-o", out]) == 0 and main(["render", "-q", "-o", out, "--occlusion-levels", "2"]) == 0
    assert seen[2:] == [0, 2]
    monkeypatch.setenv(occlusion.LEVELS_ENV_VAR, "3")
    with pytest.raises(SystemExit) as exc:
        raise SystemExit(main(["render", "-q", "-o", out]))
    assert exc.value.code == 2 and occlusion.LEVELS_ENV_VAR in capsys.readouterr().err
    monkeypatch.delenv(occlusion.LEVELS_ENV_VAR)
    capsys.readouterr()
    for bad in (["--occlusion-levels", "1"], ["--occlusion-levels", "2", "--no-occlusion"]):
        with pytest.raises(SystemExit) as exc:
            rc = main(["render", "-q", "-o", out, *bad])
            raise SystemExit(rc)
        assert exc.value.code == 2
        err = capsys.readouterr().err.strip()
        assert "--occlusion-levels" in err and "Traceback" not in err and len(err.splitlines()) == 1
    assert len(seen) == 4 and occlusion.OCCLUSION_LEVELS == before


def test_render_frames_computes_the_occlusion_at_the_levels_it_is_given(monkeypatch):
    """``render_frames(occlusion_levels=N)`` reaches ``scene_occlusion`` (no module attribute set)."""
    import relightviewer.lighting.occlusion as occlusion
    from relightviewer.render.headless import render_frames

    seen = []
    real = occlusion.scene_occlusion

    def recording(parts, progress=None, **kw):
        seen.append(kw.get("levels"))
        return real(parts, progress, levels=0)  # the cheap one: what is asked is what is recorded

    monkeypatch.setattr(occlusion, "scene_occlusion", recording)
    scene, probe = _scene(), np.ones((16, 32, 3), np.float32)
    before = occlusion.OCCLUSION_LEVELS
    for levels in (2, None, 0):
        frames = list(render_frames(scene, RenderSettings(exposure=0.0), 8, 8, [(None, None)], probe=probe,
                                    occlusion_levels=levels))
        assert len(frames) == 1
    assert seen == [2, None, 0] and occlusion.OCCLUSION_LEVELS == before
