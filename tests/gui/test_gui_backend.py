"""The GL scene backend on EGL: the GUI's worker probe path lights exactly like the command line's,
texture swaps redraw, a model keeps the probes, a failed upload changes nothing."""

from __future__ import annotations

import textwrap

import pytest
from gl_script import run_gl_script

pytestmark = [pytest.mark.gl, pytest.mark.slow]  # a GL child process per module (3-10 s)

SCRIPT = textwrap.dedent(
    r"""
    import json, sys
    from pathlib import Path
    import numpy as np
    sys.path.insert(0, sys.argv[1])
    from gl_script import egl_context
    from relightviewer.errors import RelightError
    from relightviewer.gui.backend import RendererBackend
    from relightviewer.imageio import write_image
    from relightviewer.render.settings import RenderSettings

    ctx = egl_context()
    tmp = Path(sys.argv[2])
    rng = np.random.default_rng(0)
    sky = (rng.uniform(0.2, 3.0, (32, 64, 3)) * np.linspace(2, 0.1, 32)[:, None, None]).astype(np.float32)
    write_image(tmp / "sky.exr", sky)
    out = {}
    backend = RendererBackend(ctx)
    light = backend.lighting
    noop = lambda fraction, message="": None
    out["names_at_start"] = light.probe_names()
    start = light.current  # the scene's default probe, loaded with the scene
    # the GUI's path (file read and converted in a worker, added on the main thread) and the
    # command line's (set_probe) give the same probe
    light.add_probe(light.prepare_file(tmp / "sky.exr", noop))
    mine = light.cpu_probe("sky")
    light.set_probe("direct", tmp / "sky.exr")
    direct = light.cpu_probe("direct")
    out["sh_diff"] = float(np.abs(mine.irradiance_sh - direct.irradiance_sh).max())
    out["sh_scale"] = float(np.abs(direct.irradiance_sh).max())
    out["cube_size"] = [mine.cube.shape[1], direct.cube.shape[1]]

    cam = backend.framed_camera()
    s = RenderSettings(probe="sky")
    fbo = ctx.simple_framebuffer((160, 90))
    backend.render(cam, s, 160, 90, fbo)
    before = backend.read_hdr()
    # swap the hand-made wall texture for black: the frame must be redrawn
    black = np.zeros((8, 8, 3), np.float32)
    backend.set_wall_texture("texture", backend.prepare_texture_array(black, noop))
    backend.render(cam, s.copy(wall_mode="texture"), 160, 90, fbo)
    after = backend.read_hdr()
    out["texture_changed_pixels"] = float((np.abs(after - before).max(axis=2) > 1e-4).mean())
    # the model mask (auto exposure meters on it): exactly the pixels that change when the
    # model is hidden (a black wall texture aside, the frame without the model is the sky alone)
    mask = backend.model_mask()
    backend.render(cam, s.copy(show_model=False), 160, 90, fbo)
    sky_only = backend.read_hdr()
    differs = np.abs(sky_only - before).max(axis=2) > 1e-6
    out["mask"] = {"shape": list(mask.shape), "cover": float(mask.mean()),
                   "agree": float((mask == differs).mean()), "top_row": float(mask[0].mean())}
    backend.render(cam, s.copy(wall_mode="texture"), 160, 90, fbo)

    # per-part materials: the walls become a mirror (live, next frame), nothing else changes
    from relightviewer.scene import Material, load_scene
    from relightviewer.scene.saving import save_scene
    names = [n for n, _ in backend.part_materials()]
    walls = names.index("walls")
    old_material = backend.part_materials()[walls][1]
    snap = backend.scene_snapshot()
    sw = s.copy(wall_mode="texture")
    mirror = Material("walls", "mirror", albedo=(0.0, 0.0, 0.0), f0=(0.9, 0.9, 0.9))
    backend.set_part_material(walls, mirror)
    backend.render(cam, sw, 160, 90, fbo)
    mirrored = backend.read_hdr()
    changed = np.abs(mirrored - after).max(axis=2) > 1e-4
    out["mirror_changed_pixels"] = float(changed.mean())
    out["mirror_changed_sky"] = float(changed[:8].mean())
    out["mirror_variant"] = "mirror" in backend.renderer.compiled_variants
    out["snapshot_kept_old"] = snap.parts[walls].material == old_material
    out["others_kept"] = [m for n, m in backend.part_materials() if n != "walls"] == \
        [p.material for p in snap.parts if p.name != "walls"]
    saved = load_scene(save_scene(backend.scene_snapshot(), tmp / "saved"))
    out["saved_materials_equal"] = [p.material for p in saved.parts] == [m for _, m in backend.part_materials()]
    backend.set_part_material(walls, old_material)
    backend.render(cam, sw, 160, 90, fbo)
    out["reset_diff"] = float(np.abs(backend.read_hdr() - after).max())

    # probe blend on the GPU: the renderer is linear in the light, so the frame of the blend is
    # the blend of the frames (background, diffuse E from the blended SH, reflections)
    pair = [n for n in out["names_at_start"]][:2]
    out["blend_pair"] = pair
    frames = {}
    for name in pair:
        backend.render(cam, s.copy(probe=name), 160, 90, fbo)
        frames[name] = backend.read_hdr().astype(np.float64)
    uploads = backend.renderer.stats["probe_uploads"]
    for w in (0.5, 0.0):
        light.set_blend(pair[0], pair[1], w)
        backend.render(cam, s.copy(probe="blend"), 160, 90, fbo)
        frames[w] = backend.read_hdr().astype(np.float64)
    out["blend_uploads"] = backend.renderer.stats["probe_uploads"] - uploads
    mean = 0.5 * (frames[pair[0]] + frames[pair[1]])
    out["blend_linearity"] = float(np.abs(frames[0.5] - mean).max() / mean.max())
    out["blend_w0_exact"] = bool(np.array_equal(frames[0.0], frames[pair[0]]))

    # time of day: at a capture time the day lights like that probe with its sun split off
    times = light.probe_times()
    at_capture = next(iter(times))
    light.set_time_of_day(light.prepare_time_of_day(backend.scene, noop))
    state = light.set_hour(times[at_capture])
    shadowed = s.copy(probe="time of day", sun_shadows=True)
    backend.view.render(cam, shadowed, 160, 90, fbo)
    tod = backend.read_hdr().astype(np.float64)
    backend.view.render(cam, shadowed.copy(probe=at_capture), 160, 90, fbo)  # split now (wait_for_sun)
    ref = backend.read_hdr().astype(np.float64)
    out["tod_lit"] = dict(backend.renderer.last_lighting)
    out["tod_at_capture_rel"] = float(np.median(np.abs(tod - ref) / np.maximum(ref, 1e-6)))
    state2 = light.set_hour(times[at_capture] + 1.0)
    out["tod_sun"] = state.sun is not None and state2.sun is not None
    if out["tod_sun"]:
        out["tod_sun_moved_deg"] = float(np.degrees(np.arccos(np.clip(np.dot(state.sun.direction,
                                                                           state2.sun.direction), -1, 1))))

    # a broken probe raises when prepared and leaves the current lighting
    light.select("sky")
    out["before_bad"] = light.current
    try:
        light.add_probe(light.prepare_probe("bad", np.full((6, 4, 4, 3), np.nan, np.float32)))
        out["bad_upload"] = "accepted"
    except RelightError as exc:
        out["bad_upload"] = str(exc)
    out["after_bad"] = light.current
    out["names_before_model"] = light.probe_names()

    # a user model (no probes): the current lighting stays, the old scene's probes stay selectable
    obj = tmp / "tri.obj"
    obj.write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0 0\nvt 1 0\nvt 0 1\nvn 0 0 1\nf 1/1/1 2/2/1 3/3/1\n")
    scene_probe = pair[0]
    backend.render(cam, s.copy(probe=scene_probe), 160, 90, fbo)
    out["scene_names"] = backend.scene.probe_names()
    backend.set_model(backend.prepare_model(obj, noop))
    out["current_after_model"] = light.current
    out["scene_probe"] = scene_probe
    out["names_after_model"] = light.probe_names()
    others = [n for n in out["names_after_model"] if n in out["scene_names"] and n not in (*pair, at_capture, start)]
    out["other_ready"] = [light.is_ready(n) for n in others]
    if others:
        light.add_probe(light.prepare_source(others[0], noop), select=False)
        backend.render(backend.framed_camera(), s.copy(probe=others[0]), 160, 90, fbo)
        out["selected_other"] = light.current == others[0]
    backend.release()
    print(json.dumps(out))
    """
)


def test_model_mask_is_where_the_model_was_drawn(result):
    m = result["mask"]
    assert m["shape"] == [90, 160]
    assert 0.05 < m["cover"] < 0.95  # the building and its ground, not the sky
    assert m["agree"] > 0.995  # the pixels the model changes, row 0 = top
    assert m["top_row"] < m["cover"]  # sky at the top


@pytest.fixture(scope="module")
def result(tmp_path_factory):
    d = tmp_path_factory.mktemp("backend")
    return run_gl_script(SCRIPT, str(d), timeout=180)


def test_background_probe_path_matches_renderer(result):
    assert result["cube_size"][0] == result["cube_size"][1]
    assert result["sh_diff"] <= 1e-5 * result["sh_scale"]


def test_texture_swap_redraws(result):
    assert result["texture_changed_pixels"] > 0.01


def test_bad_upload_leaves_current_probe(result):
    assert "non-finite" in result["bad_upload"]
    assert result["after_bad"] == result["before_bad"] == "sky"


def test_part_material_applies_live(result):
    assert result["mirror_changed_pixels"] > 0.02 and result["mirror_variant"]
    assert result["mirror_changed_sky"] == 0.0
    assert result["snapshot_kept_old"] and result["others_kept"]
    assert result["reset_diff"] == 0.0  # back to the scene's material: the same frame


def test_blend_frame_is_the_blend_of_the_frames(result):
    """Light is additive and the renderer linear in it: the view lit by 0.5·A + 0.5·B (cube and
    SH irradiance blended, not recomputed) is the mean of the views lit by A and by B."""
    assert len(result["blend_pair"]) == 2
    assert result["blend_linearity"] < 1e-5
    assert result["blend_w0_exact"]  # weight 0 is probe A exactly
    assert result["blend_uploads"] == 0  # both probes were on the GPU: nothing converted or uploaded


def test_time_of_day_at_a_capture_time_is_that_probe(result):
    """At a capture time the day lights with that probe's remainder and sun (shadowed), as the
    probe itself does with sun shadows."""
    assert result["tod_lit"]["shadows"] and result["tod_lit"]["sun"]
    assert result["tod_at_capture_rel"] < 1e-3
    assert result["tod_sun"]
    assert 10 < result["tod_sun_moved_deg"] < 20  # about 15 degrees an hour, moved not cross-faded


def test_saved_scene_reloads_with_the_materials_shown(result):
    assert result["saved_materials_equal"]


def test_model_keeps_probes(result):
    assert result["current_after_model"] == result["scene_probe"]
    assert set(result["names_before_model"]) <= set(result["names_after_model"])
    assert not any(result["other_ready"])  # prepared only when chosen
    if "selected_other" in result:
        assert result["selected_other"]
