"""The command line and the GUI's tools run the same task: on one small synthetic input each
front end gives the same arrays (and the task run directly gives them too); a mistake is
worded with the CLI's flag there and with the dialog's field label in the GUI."""

from __future__ import annotations

import numpy as np
import pytest

from relightviewer.cli import main
from relightviewer.errors import InputError
from relightviewer.gui import tools
from relightviewer.imageio import read_image, write_image
from relightviewer.probe.imf_envmap import latlong_to_imf


def _tool(key, values, progress=None):
    tool = tools.get_tool(key)
    ok, reason = tool.availability()
    if not ok:
        pytest.skip(reason)
    return tool.run(tool.parse({**tool.defaults(), **values}), progress or (lambda *a: None))


def test_convert_cli_and_gui_agree(tmp_path):
    from relightviewer.probe.convert import convert_probe
    from relightviewer.tasks import ConvertOptions, run_convert

    latlong = np.ones((16, 32, 3), np.float32)
    latlong[:8] *= np.array([3.0, 2.0, 1.0], np.float32)
    write_image(tmp_path / "p.exr", convert_probe(latlong, "latlong", "angular", 32))
    assert main(["probe", "convert", str(tmp_path / "p.exr"), "--from", "angular", "--to", "latlong",
                 "-o", str(tmp_path / "cli.exr"), "-q"]) == 0  # fmt: skip
    gui = _tool("convert", {"probe": str(tmp_path / "p.exr"), "layout": "angular", "output": str(tmp_path / "g.exr")})
    direct = run_convert(ConvertOptions(tmp_path / "p.exr", layout="angular")).image
    on_file = latlong_to_imf(gui.image)  # a tagged .exr lat-long is written on OpenEXR's envmap grid
    np.testing.assert_array_equal(read_image(tmp_path / "cli.exr"), on_file)
    np.testing.assert_array_equal(read_image(tmp_path / "g.exr"), on_file)
    np.testing.assert_array_equal(direct, gui.image)
    assert gui.saved == tmp_path / "g.exr"


def test_diffuse_cli_and_gui_agree(tmp_path):
    rng = np.random.default_rng(2)
    write_image(tmp_path / "sky.exr", rng.uniform(0.5, 2.0, (16, 32, 3)).astype(np.float32))
    assert main(["probe", "diffuse", str(tmp_path / "sky.exr"), "--method", "sh", "--size", "64",
                 "-o", str(tmp_path / "cli.exr"), "-q"]) == 0  # fmt: skip
    gui = _tool("diffuse", {"probe": str(tmp_path / "sky.exr"), "method": "sh", "load_as": "lighting",
                            "output": str(tmp_path / "g.exr")})  # fmt: skip
    cli = read_image(tmp_path / "cli.exr")
    np.testing.assert_array_equal(cli, gui.diffuse)
    np.testing.assert_array_equal(cli, read_image(tmp_path / "g.exr"))
    np.testing.assert_array_equal(gui.image, read_image(tmp_path / "sky.exr"))  # the probe lights through it
    shown = _tool("diffuse", {"probe": str(tmp_path / "sky.exr"), "method": "sh", "load_as": "show E/pi"})
    np.testing.assert_allclose(shown.image * np.pi, cli, rtol=1e-6)


def test_reflectance_cli_and_gui_agree(tmp_path):
    from relightviewer.intrinsic import synthetic_wall

    seq = synthetic_wall(24, 32, n_images=5, seed=4)
    for t, im in enumerate(seq.images):
        write_image(tmp_path / f"w{t}.exr", im)
    corners = "0,0,32,0,32,24,0,24"
    assert main(["reflectance", *(str(tmp_path / f"w{t}.exr") for t in range(5)), "-o", str(tmp_path / "cli.exr"),
                 "--rectify", corners, "--size", "16x12", "-q"]) == 0  # fmt: skip
    log = []
    gui = _tool("reflectance", {"images": str(tmp_path / "w*.exr"), "linearize": "none", "corners": corners,
                                "size": "16x12", "output": str(tmp_path / "g.exr")},
                lambda f, m="": log.append(f))  # fmt: skip
    cli = read_image(tmp_path / "cli.exr")
    assert gui.image.shape == (12, 16, 3) and gui.source.shape == (24, 32, 3)
    np.testing.assert_array_equal(cli, gui.image)
    np.testing.assert_array_equal(read_image(tmp_path / "g.exr"), gui.image)
    assert log == sorted(log) and log[-1] == 1.0  # one monotone progress over the stages


def test_merge_cli_and_gui_agree(tmp_path):
    from relightviewer.hdr.synthetic import make_stack, write_stack

    rng = np.random.default_rng(1)
    stack = make_stack(np.exp(rng.uniform(-3, 2, size=(16, 24, 3))), [1 / 64, 1 / 8, 1, 8], shot_noise=0,
                       read_noise=0)  # fmt: skip
    files = write_stack(tmp_path, stack)
    times = tmp_path / "image_list.txt"
    assert main(["hdr", "merge", *map(str, files), "--times", str(times), "-o", str(tmp_path / "cli.exr"),
                 "-q"]) == 0  # fmt: skip
    gui = _tool("merge", {"images": str(tmp_path / "*.png"), "times": str(times), "output": str(tmp_path / "g.exr")})
    np.testing.assert_array_equal(read_image(tmp_path / "cli.exr"), gui.image)
    # the times typed as seconds give the same merge as the list file
    seconds = " ".join(f"{t:.17g}" for t in stack.times)
    typed = _tool("merge", {"images": str(tmp_path / "*.png"), "times": seconds})
    np.testing.assert_array_equal(typed.image, gui.image)


def test_stitch_cli_and_gui_agree(tmp_path):
    from relightviewer.probe.fisheye import BACK_BASE, FisheyeLens, render_fisheye

    h = 24
    theta = (np.arange(h) + 0.5) / h * np.pi
    phi = (np.arange(2 * h) + 0.5) / (2 * h) * 2 * np.pi
    probe = (0.4 + 0.3 * np.cos(theta)[:, None, None] + 0.1 * np.sin(phi)[None, :, None]
             * np.array([1.0, 0.5, 0.2])).astype(np.float32)  # fmt: skip
    n, r = 48, 22.0
    lens = dict(fov=194.0)
    front = render_fisheye(probe, "latlong", FisheyeLens(n / 2 - 0.5, n / 2 - 0.5, r, **lens), n)
    back = render_fisheye(probe, "latlong", FisheyeLens(n / 2 - 0.5, n / 2 - 0.5, r, **lens, rotation=BACK_BASE), n)
    write_image(tmp_path / "dual.exr", np.concatenate([front, back], axis=1))
    assert main(["probe", "stitch", "--dual", str(tmp_path / "dual.exr"), "--no-refine", "-o",
                 str(tmp_path / "cli.exr"), "-q"]) == 0  # fmt: skip
    gui = _tool("stitch", {"image": str(tmp_path / "dual.exr"), "refine": "no", "encoding": "linear"})
    # values stay below the CLI's 0.98 clip level for single frames, so the clip cannot differ
    np.testing.assert_array_equal(read_image(tmp_path / "cli.exr"), gui.image)


def test_the_same_mistake_named_by_flag_on_the_cli_and_by_field_in_the_gui(tmp_path, capsys):
    for t in range(2):
        write_image(tmp_path / f"w{t}.exr", np.full((8, 8, 3), 1.0 + t, np.float32))
    assert main(["reflectance", str(tmp_path / "w0.exr"), str(tmp_path / "w1.exr"), "-o", str(tmp_path / "r.exr"),
                 "--rectify", "1,2,3"]) == 2  # fmt: skip
    assert "--rectify '1,2,3': expected 8 finite numbers" in capsys.readouterr().err
    tool = tools.get_tool("reflectance")
    values = {**tool.defaults(), "images": str(tmp_path / "w*.exr"), "linearize": "none"}
    for field, bad, words in (("corners", "1,2,3", "rectify corners '1,2,3': expected 8 finite numbers"),
                              ("size", "big", "texture size WxH 'big'"),
                              ("linearize", "banana", "photo encoding (linearize) 'banana'")):  # fmt: skip
        with pytest.raises(InputError) as caught:
            tool.parse({**values, field: bad})
        assert words in str(caught.value) and "--" not in str(caught.value), str(caught.value)
    with pytest.raises(InputError) as caught:  # a combination: reported when the dialog is submitted
        tool.parse({**values, "size": "8x8"})
    assert str(caught.value) == ("Compute reflectance map: texture size WxH is the size of the rectified texture: "
                                 "give rectify corners too")  # fmt: skip
    write_image(tmp_path / "square.exr", np.ones((8, 8, 3), np.float32))
    convert = tools.get_tool("convert")
    with pytest.raises(InputError) as caught:  # a hint from the core, raised while the task runs
        convert.run(convert.parse({"probe": str(tmp_path / "square.exr"), "layout": "auto", "output": ""}),
                    lambda *a: None)  # fmt: skip
    assert "set its layout to angular or mirrorball" in str(caught.value) and "--" not in str(caught.value)
