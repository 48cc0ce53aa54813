"""``relightviewer render`` sequences: --turntable N and --hour / --weight ranges, numbered files,
one GL context for the whole sequence, every output checked before the first frame."""

from __future__ import annotations

import numpy as np
import pytest

from relightviewer.cli import main
from relightviewer.imageio import read_image, write_image
from relightviewer.probe.layouts import latlong_directions
from relightviewer.scene import Material, Part
from relightviewer.scene.procedural import quad
from relightviewer.scene.saving import write_obj

pytestmark = pytest.mark.gl

SIZE = ["--size", "64x48", "--no-occlusion", "-q"]


def _walls() -> Part:
    """An L of two walls (a model that looks different from the opposite side), as one part."""
    white = Material("white", "diffuse")
    a = quad("front", (-1, 0, 0), (2, 0, 0), (0, 1.5, 0), white)
    b = quad("side", (1, 0, 0), (0, 0, -1.5), (0, 1, 0), white)
    return Part("walls", np.concatenate([a.positions, b.positions]), np.concatenate([a.normals, b.normals]),
                np.concatenate([a.uvs, b.uvs]), np.concatenate([a.indices, b.indices + 4]), white)  # fmt: skip


@pytest.fixture
def model(tmp_path):
    """``[--model, --probe]`` arguments: the L of walls under a small sky brighter towards +X and up."""
    obj = tmp_path / "walls.obj"
    write_obj(obj, _walls())
    d = latlong_directions(16)
    sky = (1.0 + 0.8 * d[..., 0:1] + 0.5 * d[..., 1:2]) * np.array([1.0, 0.9, 0.7])
    probe = tmp_path / "sky.hdr"
    write_image(probe, sky.astype(np.float32))
    return ["--model", str(obj), "--probe", str(probe)]


def test_turntable_frames_are_the_single_renders_in_one_context(tmp_path, model, monkeypatch, gl_ctx):
    import relightviewer.render.headless as headless

    def single(name, camera):
        out = tmp_path / f"{name}.png"
        assert main(["render", "-o", str(out), "--hdr-out", str(tmp_path / f"{name}.exr"), "--camera", camera,
                     *SIZE, *model]) == 0  # fmt: skip
        return read_image(out), read_image(tmp_path / f"{name}.exr")

    ldr0, hdr0 = single("az20", "20,25,6")
    _, hdr90 = single("az110", "110,25,6")
    _, hdr180 = single("az200", "200,25,6")
    contexts = []
    create = headless.create_headless_context
    monkeypatch.setattr(headless, "create_headless_context", lambda: contexts.append(1) or create())
    frames = tmp_path / "spin"
    assert main(["render", "-o", f"{frames}/", "--hdr-out", f"{frames}/", "--turntable", "4",
                 "--camera", "20,25,6", *SIZE, *model]) == 0  # fmt: skip
    assert contexts == [1]  # the whole sequence in one GL context
    names = sorted(p.name for p in frames.iterdir())
    assert names == [f"frame_{k:04d}.{ext}" for k in range(4) for ext in ("exr", "png")]
    # frame 0 is the single render at the --camera azimuth (auto exposure metered on it in both)
    np.testing.assert_array_equal(read_image(frames / "frame_0000.png"), ldr0)
    np.testing.assert_allclose(read_image(frames / "frame_0000.exr"), hdr0, rtol=1e-6, atol=1e-7)
    # frame N/2 is the view from the opposite side: the single render at azimuth + 180
    half = read_image(frames / "frame_0002.exr")
    np.testing.assert_allclose(half, hdr180, rtol=1e-6, atol=1e-7)
    assert np.abs(half - hdr0).mean() > 0.05 * hdr0.mean()  # and that is another picture
    # frame 1 is a quarter turn on, the azimuth growing (counter-clockwise seen from above)
    np.testing.assert_allclose(read_image(frames / "frame_0001.exr"), hdr90, rtol=1e-6, atol=1e-7)


@pytest.mark.slow  # the default scene's day of probes, prepared once: 3-5 s on the VM
def test_hour_sequence_files_and_brightness_towards_noon(tmp_path, capsys, gl_ctx):
    out = tmp_path / "day"
    rc = main(["render", "-o", f"{out}/house_%03d.png", "--hdr-out", f"{out}/house_%03d.exr", "--hour", "8:12:2",
               "--exposure", "0", "--size", "48x32", "--no-occlusion"])  # fmt: skip
    assert rc == 0
    assert sorted(p.name for p in out.iterdir()) == [f"house_{k:03d}.{e}" for k in range(3) for e in ("exr", "png")]
    err = capsys.readouterr().err
    assert "frame 3/3" in err and "wrote 3 frames" in err  # progress on the console
    hdr = [read_image(out / f"house_{k:03d}.exr").mean() for k in range(3)]
    ldr = [read_image(out / f"house_{k:03d}.png").mean() for k in range(3)]
    assert hdr[0] < hdr[1] < hdr[2]  # 8 h, 10 h, noon
    assert ldr[0] < ldr[1] < ldr[2]  # the held exposure shows it


@pytest.mark.slow  # three default-scene frames and one single render: 3-5 s on the VM
def test_blend_weight_sequence_is_linear_in_the_weight(tmp_path, gl_ctx):
    out = tmp_path / "blend"
    common = ["--exposure", "0", "--size", "32x24", "--no-occlusion", "-q"]
    assert main(["render", "-o", f"{out}/", "--hdr-out", f"{out}/", "--blend", "noon", "overcast",
                 "--weight", "0:1:0.5", *common]) == 0  # fmt: skip
    f = [read_image(out / f"frame_{k:04d}.exr").astype(np.float64) for k in range(3)]
    assert len(list(out.iterdir())) == 6
    np.testing.assert_allclose(f[1], (f[0] + f[2]) / 2, atol=1e-4 * f[0].max())
    assert main(["render", "-o", str(tmp_path / "noon.png"), "--hdr-out", str(tmp_path / "noon.exr"),
                 "--probe-name", "noon", *common]) == 0  # fmt: skip
    np.testing.assert_allclose(f[0], read_image(tmp_path / "noon.exr"), rtol=1e-5, atol=1e-6)


def test_sequence_outputs_are_checked_before_the_first_frame(tmp_path, model, capsys, monkeypatch):
    import relightviewer.render.headless as headless

    def no_render(*args, **kwargs):
        raise AssertionError("rendered despite a bad output")

    monkeypatch.setattr(headless, "create_headless_context", no_render)
    texture = tmp_path / "in_2.png"
    write_image(texture, np.full((4, 4, 3), 0.5, np.float32))
    (tmp_path / "old").mkdir()
    (tmp_path / "old" / "frame_0001.png").write_bytes(b"an earlier run")
    model_only = model[:2]
    for argv, message in (
        (["-o", str(tmp_path / "one.png"), "--turntable", "3"], "needs -o as a folder (frames/) or a pattern"),
        (["-o", str(tmp_path / "a_%d_%d.png"), "--turntable", "3"], "one frame number"),
        (["-o", str(tmp_path / "a_%04d.png")], "is a frame-number pattern, but one frame is rendered"),
        (["-o", str(tmp_path / "in_%d.png"), "--turntable", "3", "--texture", str(texture)],
         "refusing to overwrite an input"),
        (["-o", f"{tmp_path}/old/", "--turntable", "3"], "frame_0001.png: exists already; give --force"),
        (["-o", f"{tmp_path}/s/", "--hdr-out", f"{tmp_path}/t/", "--turntable", "2"], "would create two folders"),
        (["-o", f"{tmp_path}/s/", "--hdr-out", f"{tmp_path}/s/x.png", "--turntable", "2"], "--hdr-out as a folder"),
        (["-o", f"{tmp_path}/s/", "--turntable", "0"], "--turntable must be 1"),
        (["-o", f"{tmp_path}/s/", "--hour", "6:18:0"], "the step must be non-zero"),
        (["-o", f"{tmp_path}/s/", "--hour", "18:6:1"], "the step must be non-zero and go from START towards STOP"),
        (["-o", f"{tmp_path}/s/", "--hour", "6:18"], "--hour must be a finite number of hours or START:STOP:STEP"),
        (["-o", f"{tmp_path}/s/", "--hour", "0:1e9:1e-3"], "at most 100000"),
        (["-o", f"{tmp_path}/s/", "--blend", "a", "b", "--weight", "0:2:0.5"], "--weight must be between 0 and 1"),
        (["-o", f"{tmp_path}/s/", "--turntable", "4", "--hour", "8:12:1"], "two sequences"),
    ):
        extra = model_only if "--texture" in argv or "--hour" in argv or "--blend" in argv else model
        assert main(["render", *argv, *SIZE, *extra]) == 2, argv
        err = capsys.readouterr().err
        assert message in err and "Traceback" not in err, (argv, err)
    assert (tmp_path / "old" / "frame_0001.png").read_bytes() == b"an earlier run"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["in_2.png", "old", "sky.hdr", "walls.obj"]


def test_a_failed_sequence_leaves_no_frames_and_no_folder(tmp_path, model, monkeypatch, gl_ctx):
    """All frames or none (the command's output transaction), and the folder it made goes again."""
    import relightviewer.commands.render as render_command

    calls = []

    def fail_on_the_third_frame(light):
        calls.append(light)
        if len(calls) == 3:
            raise KeyboardInterrupt
        return light

    frames = render_command._frames
    monkeypatch.setattr(render_command, "_frames",
                        lambda *a: (fail_on_the_third_frame(f) for f in frames(*a)))  # fmt: skip
    rc = main(["render", "-o", f"{tmp_path}/new/deeper/", "--turntable", "4", "--exposure", "0", *SIZE, *model])
    assert rc == 130  # Ctrl-C after two frames were written
    assert len(calls) == 3 and sorted(p.name for p in tmp_path.iterdir()) == ["sky.hdr", "walls.obj"]


def test_force_replaces_the_frames_of_an_earlier_run(tmp_path, model, gl_ctx):
    frames = tmp_path / "f_%02d.png"
    (tmp_path / "f_01.png").write_bytes(b"an earlier run")
    assert main(["render", "-o", str(frames), "--turntable", "2", "--force", "--exposure", "0", *SIZE, *model]) == 0
    assert read_image(tmp_path / "f_01.png").shape == (48, 64, 3)
    assert read_image(tmp_path / "f_00.png").shape == (48, 64, 3)
