"""The Tools menu without a window: each tool calls its offline module on a small input with a
known answer, results flow into the scene through the app state, errors and cancel leave it."""

from __future__ import annotations

import threading

import numpy as np
import pytest
from fakes import FakeBackend, clipped_wall, tool_available

from relightviewer.errors import InputError, OutputError
from relightviewer.gui import tools
from relightviewer.gui.state import AppState
from relightviewer.imageio import read_image, write_image


def _progress_log():
    log = []
    return log, lambda fraction, message="": log.append((fraction, message))


def test_every_tool_listed_with_availability():
    table = tools.available_tools()
    assert set(table) == {"merge", "stitch", "convert", "diffuse", "reflectance"}
    for key, (ok, reason) in table.items():
        assert ok == (reason == ""), key
        if not ok:
            assert tools.get_tool(key).function in reason or "cannot be imported" in reason


def test_missing_module_disables_tool_with_reason():
    tool = tools.Tool("x", "Frobnicate", "relightviewer.no_such_module", "frob", [], lambda *a: None)
    ok, reason = tool.availability()
    assert not ok and "relightviewer.no_such_module.frob" in reason
    with pytest.raises(InputError, match="not available"):
        tool.run({}, lambda *a: None)


def test_parse_names_the_bad_field(tmp_path):
    tool = tools.get_tool("convert")
    with pytest.raises(InputError, match="probe file is required"):
        tool.parse({"probe": "", "layout": "auto", "output": ""})
    with pytest.raises(InputError, match="no such file"):
        tool.parse({"probe": str(tmp_path / "nope.hdr"), "layout": "auto", "output": ""})
    (tmp_path / "p.hdr").write_bytes(b"x")
    with pytest.raises(InputError, match="its layout must be one of"):
        tool.parse({"probe": str(tmp_path / "p.hdr"), "layout": "hexagon", "output": ""})
    with pytest.raises(InputError, match="folder .* does not exist"):
        tool.parse({"probe": str(tmp_path / "p.hdr"), "layout": "auto", "output": str(tmp_path / "no" / "o.exr")})
    with pytest.raises(InputError, match="must be a number"):
        tools.get_tool("stitch").parse({"image": str(tmp_path / "p.hdr"), "fov": "wide", "output": ""})


def test_expand_paths(tmp_path):
    for name in ("b.png", "a.png", "c.txt"):
        (tmp_path / name).write_bytes(b"x")
    assert [p.name for p in tools.expand_paths(str(tmp_path / "*.png"))] == ["a.png", "b.png"]
    assert [p.name for p in tools.expand_paths(f"{tmp_path / 'b.png'};{tmp_path / 'c.txt'}")] == ["b.png", "c.txt"]
    with pytest.raises(InputError, match="no such file"):
        tools.expand_paths(str(tmp_path / "zzz.png"))
    assert tools.expand_paths("  ") == []


def test_merge_exposures_recovers_relative_radiance(tmp_path):
    tool_available("merge")
    from relightviewer.hdr.synthetic import make_stack, write_stack

    rng = np.random.default_rng(1)
    radiance = np.exp(rng.uniform(-3, 2, size=(24, 32, 3)))
    stack = make_stack(radiance, [1 / 64, 1 / 16, 1 / 4, 1, 4], shot_noise=0, read_noise=0)
    files = write_stack(tmp_path, stack)
    tool = tools.get_tool("merge")
    params = tool.parse({"images": str(tmp_path / "*.png"), "times": str(tmp_path / "image_list.txt"),
                         "method": "debevec1997", "load_as": "wall:radiance",
                         "output": str(tmp_path / "merged.exr")})  # fmt: skip
    assert len(params["images"]) == len(files)
    log, progress = _progress_log()
    result = tool.run(params, progress)
    assert result.kind == "wall:radiance" and result.image.shape == (24, 32, 3)
    # relative radiance: the merged map is the true one up to one scale per channel
    ratio = np.log(result.image / radiance)
    assert ratio.reshape(-1, 3).std(axis=0).max() < 0.15
    np.testing.assert_allclose(read_image(tmp_path / "merged.exr"), result.image, rtol=1e-3)
    assert result.saved == tmp_path / "merged.exr"
    # the output may not overwrite an input
    params["output"] = files[0]
    with pytest.raises(OutputError):
        tool.run(params, progress)


def test_convert_angular_probe_to_latlong(tmp_path):
    tool_available("convert")
    from relightviewer.probe.convert import convert_probe

    latlong = np.ones((32, 64, 3), np.float32)
    latlong[:16] *= 3.0  # bright sky, dark ground
    angular = convert_probe(latlong, "latlong", "angular", 64)
    write_image(tmp_path / "probe_angular.exr", angular)
    tool = tools.get_tool("convert")
    result = tool.run(tool.parse({"probe": str(tmp_path / "probe_angular.exr"), "layout": "angular",
                                  "output": ""}), lambda *a: None)  # fmt: skip
    assert result.kind == "probe" and result.name == "probe_angular"
    img = result.image
    assert img.shape[1] == 2 * img.shape[0]
    h = img.shape[0]
    assert np.median(img[: h // 4]) == pytest.approx(3.0, rel=0.05)
    assert np.median(img[-h // 4 :]) == pytest.approx(1.0, rel=0.05)


@pytest.mark.parametrize("load_as", ["lighting", "show E/pi"])
def test_diffuse_probe_white_furnace(tmp_path, load_as):
    """Radiance c everywhere has irradiance E = πc in every direction."""
    tool_available("diffuse")
    c = 2.5
    write_image(tmp_path / "const.exr", np.full((32, 64, 3), c, np.float32))
    tool = tools.get_tool("diffuse")
    result = tool.run(tool.parse({"probe": str(tmp_path / "const.exr"), "method": "sh", "load_as": load_as,
                                  "output": str(tmp_path / "E.exr")}), lambda *a: None)  # fmt: skip
    np.testing.assert_allclose(read_image(tmp_path / "E.exr"), np.pi * c, rtol=1e-3)
    if load_as == "lighting":
        np.testing.assert_allclose(result.image, c)
        np.testing.assert_allclose(result.diffuse, np.pi * c, rtol=1e-3)
    else:
        np.testing.assert_allclose(result.image, c, rtol=1e-3)  # E/π reads as radiance
        assert result.diffuse is None


def test_diffuse_tool_defaults_to_auto_like_the_cli(tmp_path):
    """The dialog's default is the command line's ``auto``, and the probe's name says what it chose."""
    from relightviewer.tasks.diffuse import DiffuseOptions

    tool_available("diffuse")
    tool = tools.get_tool("diffuse")
    assert tool.defaults()["method"] == "auto" == DiffuseOptions.__dataclass_fields__["method"].default
    write_image(tmp_path / "const.exr", np.full((16, 32, 3), 1.5, np.float32))
    values = {**tool.defaults(), "probe": str(tmp_path / "const.exr")}
    result = tool.run(tool.parse(values), lambda *a: None)
    assert result.name in ("const (diffuse: auto: sh)", "const (diffuse: auto: exact)"), result.name
    np.testing.assert_allclose(result.diffuse, np.pi * 1.5, rtol=2e-3)


def test_reflectance_map_up_to_one_scale(tmp_path):
    tool_available("reflectance")
    rng = np.random.default_rng(3)
    h, w = 24, 32
    reflectance = rng.uniform(0.2, 0.9, size=(h, w, 3)).astype(np.float32)
    files = []
    for t in range(7):
        # sun and sky: a different brightness per photo and a shadow edge that moves across the
        # wall (illumination derivatives are sparse, Weiss's assumption)
        light = np.full((h, w, 3), 1.0 + 0.5 * t)
        light[:, : 4 * t + 2] *= 0.3
        light[3 * t : 3 * t + 5, :] *= 0.5
        path = tmp_path / f"wall_{t}.exr"
        write_image(path, (reflectance * light).astype(np.float32))
        files.append(path)
    tool = tools.get_tool("reflectance")
    result = tool.run(tool.parse({"images": str(tmp_path / "wall_*.exr"), "linearize": "none", "output": ""}),
                      lambda *a: None)  # fmt: skip
    assert result.kind == "wall:reflectance"
    log_ratio = np.log(result.image / reflectance)
    assert log_ratio.reshape(-1, 3).std(axis=0).max() < 0.1


def test_reflectance_tool_leaves_out_clipped_codes(tmp_path):
    """As on the command line: clipped LDR codes are excluded per sample (load_sequence's mask),
    so the sunlit half is recovered from the photos where it is not clipped."""
    tool_available("reflectance")
    from relightviewer.intrinsic import estimate_reflectance

    reflectance, photos = clipped_wall(tmp_path)
    assert np.mean(np.stack(photos) >= 1.0) > 0.2  # many samples really are clipped
    tool = tools.get_tool("reflectance")
    values = tool.defaults()
    values.update(images=str(tmp_path / "wall_*.png"), linearize="none")
    result = tool.run(tool.parse(values), lambda *a: None)
    assert result.kind == "wall:reflectance" and "LDR" in result.name
    spread = np.log(result.image / reflectance).reshape(-1, 3).std(axis=0).max()
    assert spread < 0.12
    # the same photos without the clipping mask: the clipped half poisons the median
    naive = estimate_reflectance(photos).reflectance
    assert np.log(naive / reflectance).reshape(-1, 3).std(axis=0).max() > 3 * spread
    # a user mask that excludes everything but a corner is applied too (load_sequence's mask)
    mask = np.zeros((32, 40, 3), np.float32)
    mask[:8, :8] = 1.0
    write_image(tmp_path / "mask.exr", mask)
    values.update(mask=str(tmp_path / "mask.exr"), invert_mask="yes")
    inverted = tool.run(tool.parse(values), lambda *a: None).image
    assert inverted.shape == (32, 40, 3) and np.isfinite(inverted).all()
    assert not np.allclose(inverted, result.image)


def test_reflectance_tool_linearize_and_rectify_fields(tmp_path):
    tool_available("reflectance")
    reflectance, photos = clipped_wall(tmp_path)
    tool = tools.get_tool("reflectance")
    values = tool.defaults()
    assert values["linearize"] == "srgb"
    values.update(images=str(tmp_path / "wall_*.png"))
    for field, bad, message in (("linearize", "gamma:99", "gamma"), ("corners", "1,2,3", "8 finite numbers"),
                                ("size", "big", "WIDTHxHEIGHT")):  # fmt: skip
        with pytest.raises(InputError, match=message):
            tool.parse({**values, field: bad})
    srgb = tool.run(tool.parse(values), lambda *a: None)
    linear = tool.run(tool.parse({**values, "linearize": "none"}), lambda *a: None)
    # sRGB decoding expands the contrast of the codes: the log-reflectance spreads more
    assert np.log(srgb.image).std() > 1.3 * np.log(linear.image).std()
    # corners: the reflectance map rectified to the size asked for; the unrectified one is kept
    corners = "0,0,40,0,40,32,0,32"
    rect = tool.run(tool.parse({**values, "linearize": "none", "corners": corners, "size": "20x16"}),
                    lambda *a: None)  # fmt: skip
    assert rect.image.shape == (16, 20, 3)
    np.testing.assert_allclose(rect.source, linear.image, rtol=1e-5)
    np.testing.assert_allclose(rect.image, linear.image.reshape(16, 2, 20, 2, 3).mean(axis=(1, 3)), rtol=1e-4)
    with pytest.raises(InputError, match="corners"):
        tool.run(tool.parse({**values, "size": "20x16"}), lambda *a: None)


def test_tool_result_loaded_into_scene(tmp_path):
    tool_available("diffuse")
    write_image(tmp_path / "const.exr", np.full((16, 32, 3), 1.0, np.float32))
    state = AppState(FakeBackend())
    state.open_dialog("tool:diffuse")
    state.dialog.fields["probe"] = str(tmp_path / "const.exr")
    assert state.submit_dialog()
    assert state.runner.wait_all(30)
    state.poll()
    assert state.last_error is None, state.last_error
    name = state.settings.probe
    assert name.startswith("const (diffuse") and name in state.probes
    # the tool's diffuse map (E = π everywhere) lights: its SH projection is the constant π
    sh = state.backend.lighting.cpu_probe(name).irradiance_sh
    assert sh[0, 0] * 0.28209479 == pytest.approx(np.pi, rel=1e-3)
    assert np.abs(sh[1:]).max() < 1e-3 * sh[0, 0]


def test_tool_error_stays_in_dialog_or_panel_and_scene_unchanged(tmp_path):
    state = AppState(FakeBackend())
    state.open_dialog("tool:convert")
    assert not state.submit_dialog()  # no probe given: the dialog shows why and stays open
    assert "required" in state.dialog.error
    # a file that exists but is not an image: the job fails, the panel shows it
    (tmp_path / "junk.hdr").write_bytes(b"#?RADIANCE\n\x00garbage")
    state.dialog.fields["probe"] = str(tmp_path / "junk.hdr")
    assert state.submit_dialog()
    assert state.runner.wait_all(30)
    state.poll()
    assert "junk.hdr" in state.last_error
    assert state.probes == ["noon", "overcast"] and state.settings.probe == "noon"


def test_tool_cancel(tmp_path):
    tool_available("convert")
    write_image(tmp_path / "sky.exr", np.ones((16, 32, 3), np.float32))
    state = AppState(FakeBackend())
    gate = threading.Event()
    prepare = state.lighting.prepare_array

    def held(*args, **kwargs):  # the worker waits here; its progress call raises once cancelled
        while not gate.wait(0.01):
            args[2](0.9, "waiting")
        return prepare(*args, **kwargs)

    state.lighting.prepare_array = held
    job = state.run_tool("convert", {"probe": str(tmp_path / "sky.exr"), "layout": "auto", "output": ""})
    job.cancel()
    assert state.runner.wait_all(30)
    gate.set()
    state.poll()
    assert job.state == "cancelled" and state.probes == ["noon", "overcast"] and state.last_error is None


def test_stitch_dual_fisheye_round_trip(tmp_path):
    """Photograph a known probe with two synthetic back-to-back fisheyes; stitching gives it back."""
    tool_available("stitch")
    from relightviewer.probe.fisheye import BACK_BASE, FisheyeLens, render_fisheye

    h = 32
    theta = (np.arange(h) + 0.5) / h * np.pi
    phi = (np.arange(2 * h) + 0.5) / (2 * h) * 2 * np.pi
    probe = (1.0 + 0.8 * np.cos(theta)[:, None, None] + 0.3 * np.sin(phi)[None, :, None]
             * np.array([1.0, 0.5, 0.2])).astype(np.float32)  # fmt: skip
    n, r = 64, 30.0
    front = render_fisheye(probe, "latlong", FisheyeLens(n / 2 - 0.5, n / 2 - 0.5, r, 194.0), n)
    back = render_fisheye(probe, "latlong", FisheyeLens(n / 2 - 0.5, n / 2 - 0.5, r, 194.0, rotation=BACK_BASE), n)
    write_image(tmp_path / "dual.exr", np.concatenate([front, back], axis=1))
    tool = tools.get_tool("stitch")
    log, progress = _progress_log()
    result = tool.run(tool.parse({"image": str(tmp_path / "dual.exr"), "fov": "194", "lens": "equidistant",
                                  "encoding": "linear", "refine": "no", "output": ""}), progress)  # fmt: skip
    assert result.kind == "probe"
    out = result.image
    assert out.shape[1] == 2 * out.shape[0]
    # compare away from the poles and the rim seam, on the stitched map's own grid
    from relightviewer.probe.convert import convert_probe

    expected = convert_probe(probe, "latlong", "latlong", out.shape[0])
    rows = slice(out.shape[0] // 6, -out.shape[0] // 6)
    rel = np.abs(out[rows] - expected[rows]) / expected[rows]
    assert np.median(rel) < 0.05
    assert log and log[-1][0] >= 0.9  # progress reached the end


def test_merge_tool_has_the_command_lines_bracket_options(tmp_path):
    """EV step, alignment, deghosting and RAW white balance reach the task as on the command line."""
    tool_available("merge")
    from relightviewer.hdr.raw import WHITE_BALANCES
    from relightviewer.hdr.synthetic import make_stack, write_stack

    fields = {f.name: f for f in tools.get_tool("merge").fields}
    assert fields["raw_wb"].choices == WHITE_BALANCES and fields["align"].choices[0] == "none"
    rng = np.random.default_rng(2)
    radiance = np.exp(rng.uniform(-3, 2, size=(24, 32, 3)))
    stack = make_stack(radiance, [1 / 16, 1 / 4, 1, 4], shot_noise=0, read_noise=0)
    write_stack(tmp_path, stack)
    tool = tools.get_tool("merge")
    values = {"images": str(tmp_path / "*.png"), "ev_step": "2", "deghost": "1.5", "align": "translation",
              "load_as": "probe", "output": ""}  # fmt: skip
    params = tool.parse(values)
    assert params["ev_step"] == 2.0 and params["deghost"] == 1.5 and params["align"] == "translation"
    result = tool.run(params, _progress_log()[1])
    ratio = np.log(result.image / radiance[: result.image.shape[0], : result.image.shape[1]])
    assert ratio.reshape(-1, 3).std(axis=0).max() < 0.2  # exposures from the EV step: relative radiance
    for field, bad, said in (("deghost", "lots", "deghost, stops"), ("deghost", "0", "deghost, stops"),
                             ("ev_step", "-1", "EV step")):  # fmt: skip
        with pytest.raises(InputError, match=said):
            tool.parse({**values, field: bad})
