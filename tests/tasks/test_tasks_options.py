"""Task options check themselves with messages that name options in plain words (no CLI flag);
each front end words an OptionError its own way; the progress sub-range helper."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from relightviewer.errors import InputError, OptionError
from relightviewer.imageio import write_image
from relightviewer.progress import sub_range
from relightviewer.tasks import (
    ConvertOptions,
    DiffuseOptions,
    MergeOptions,
    ReflectanceOptions,
    ResponseOptions,
    StitchOptions,
    parsing,
)


@pytest.fixture()
def files(tmp_path):
    """Two small HDR images, a bracket-like pair of PNGs and an exposure list."""
    for k in range(2):
        write_image(tmp_path / f"h{k}.exr", np.full((8, 16, 3), 1.0 + k, np.float32))
        write_image(tmp_path / f"l{k}.png", np.full((8, 16, 3), 40 * (k + 1), np.uint8))
    (tmp_path / "list.txt").write_text("l0.png 1/60\nl1.png 1/30\n")
    return tmp_path


def _bad_options(d):
    h = [d / "h0.exr", d / "h1.exr"]
    pngs = [d / "l0.png", d / "l1.png"]
    return [
        (lambda: ConvertOptions(h[0], to="hexagon"), "output layout"),
        (lambda: ConvertOptions(h[0], layout="blob"), "input layout"),
        (lambda: ConvertOptions(h[0], size=0), "size 0"),
        (lambda: ConvertOptions(h[0], rotation=(1.0, 2.0)), "rotation"),
        (lambda: DiffuseOptions(h[0], size=0), "size 0"),
        (lambda: DiffuseOptions(h[0], method="fast"), "method"),
        (lambda: DiffuseOptions(h[0], tolerance=0.0), "tolerance"),
        (lambda: DiffuseOptions(h[0], order=-1), "SH order"),
        (lambda: DiffuseOptions(h[0], source_height=8), "exact"),
        (lambda: DiffuseOptions(h[0], window="square"), "SH window"),
        (lambda: MergeOptions(pngs[:1]), "at least two exposures"),
        (lambda: MergeOptions(pngs, samples=3), "samples 3"),
        (lambda: MergeOptions(pngs, smoothness=-1.0), "smoothness"),
        (lambda: MergeOptions(pngs, times=(1 / 60,)), "exposure times"),
        (lambda: MergeOptions(pngs, times=(1 / 60, -1.0)), "positive"),
        (lambda: MergeOptions(pngs, times=d / "nope.txt"), "no such exposure list file"),
        (lambda: MergeOptions(pngs, exclude_color=(0, 0)), "excluded colour"),
        (lambda: MergeOptions(pngs, output=d / "o.png"), ".hdr or .exr"),
        (lambda: MergeOptions(pngs, response=d / "c.csv", save_response=d / "d.csv"), "cannot be combined"),
        (lambda: MergeOptions(pngs, weights="heavy"), "weights"),
        (lambda: ResponseOptions(pngs, output=d / "c.txt"), ".csv"),
        (lambda: StitchOptions(front=h[:1], back=()), "front and back"),
        (lambda: StitchOptions(front=h[:1], back=h[1:], dual=h[:1]), "not both"),
        (lambda: StitchOptions(dual=h[:1], size=1), "size 1"),
        (lambda: StitchOptions(dual=h[:1], times=(1.0,)), "at least two exposures"),
        (lambda: StitchOptions(dual=h, times=(1.0,)), "1 exposure times for 2"),
        (lambda: StitchOptions(dual=h[:1], circles=((1, 2, 3),)), "two circles"),
        (lambda: StitchOptions(dual=h[:1], lens="pinhole"), "lens model"),
        (lambda: StitchOptions(dual=h[:1], fov=-1.0), "field of view"),
        (lambda: ReflectanceOptions(()), "at least 2 photos"),
        (lambda: ReflectanceOptions(h, normalize="max"), "scale rule"),
        (lambda: ReflectanceOptions(h, corners=(1, 2, 3)), "expected 8 finite numbers"),
        (lambda: ReflectanceOptions(h, size=(10, 10)), "rectify corners"),
        (lambda: ReflectanceOptions(h, corners=np.zeros((4, 2)), size=(0, 4)), "width and height"),
        (lambda: ReflectanceOptions(h, albedo=0.0), "albedo"),
        (lambda: ReflectanceOptions(h, percentile=101.0), "percentile"),
    ]


def test_options_refuse_bad_values_without_naming_a_flag(files):
    for make, words in _bad_options(files):
        with pytest.raises(InputError) as caught:
            make()
        message = str(caught.value)
        assert words in message, (words, message)
        assert "--" not in message, message


def test_good_options_are_normalised(files):
    o = MergeOptions([str(files / "l0.png"), str(files / "l1.png")], times=str(files / "list.txt"))
    assert o.images == (files / "l0.png", files / "l1.png") and o.times == files / "list.txt"
    r = ReflectanceOptions([files / "h0.exr", files / "h1.exr"], corners=[[0, 0], [16, 0], [16, 8], [0, 8]],
                           size=[8, 4])  # fmt: skip
    assert r.corners == ((0.0, 0.0), (16.0, 0.0), (16.0, 8.0), (0.0, 8.0)) and r.size == (8, 4)
    assert DiffuseOptions(files / "h0.exr", window="none").window is None
    with pytest.raises(dataclasses.FrozenInstanceError):  # a task's options do not change under it
        o.method = "robertson2003"


def test_parsers_word_options_plainly_and_front_ends_rename_them():
    cases = [
        (lambda: parsing.parse_corners("1,2,3"), "corners", "rectify corners '1,2,3'"),
        (lambda: parsing.parse_size("big"), "size", "texture size 'big'"),
        (lambda: parsing.parse_linearize("gamma:99"), "linearize", "linearisation gamma:99"),
        (lambda: parsing.parse_rotation("x"), "rotation", "rotation 'x'"),
        (lambda: parsing.parse_times("fast"), "times", "exposure times 'fast'"),
        (lambda: parsing.parse_circle("1,2"), "circle", "circle '1,2'"),
        (lambda: parsing.parse_ints("1,2", 3, "exclude_color", "excluded colour"), "exclude_color", "needs 3"),
        (lambda: parsing.parse_numbers("a,b", "roughness", "roughness"), "roughness", "roughness 'a,b'"),
    ]
    for parse, option, plain in cases:
        with pytest.raises(OptionError) as caught:
            parse()
        exc = caught.value
        assert exc.option == option and plain in str(exc) and "--" not in str(exc)
        assert "--flag" in exc.worded({option: "--flag"}) and "--flag" not in str(exc)


def test_parsers_return_typed_values(tmp_path):
    np.testing.assert_array_equal(parsing.parse_corners("0,0,4,0,4,2,0,2"), [[0, 0], [4, 0], [4, 2], [0, 2]])
    assert parsing.parse_size("640x480") == (640, 480)
    assert parsing.parse_rotation("90") == (90.0, 0.0, 0.0)
    assert parsing.parse_times("1/250, 1/60 0.5") == pytest.approx((0.004, 1 / 60, 0.5))
    (tmp_path / "t.txt").write_text("a.png 1\n")
    assert parsing.parse_times(str(tmp_path / "t.txt")) == tmp_path / "t.txt"
    assert parsing.parse_circle("10,20,5") == (10.0, 20.0, 5.0)
    assert parsing.parse_ints("0, 0, 255", 3, "c", "c") == (0, 0, 255)
    assert parsing.parse_linearize("srgb").kind == "srgb"


def test_core_layout_hint_names_no_flag(tmp_path):
    from relightviewer.probe.io import read_probe

    write_image(tmp_path / "square.exr", np.ones((8, 8, 3), np.float32))
    with pytest.raises(OptionError) as caught:
        read_probe(tmp_path / "square.exr")
    assert "--" not in str(caught.value) and "set the layout to angular or mirrorball" in str(caught.value)
    assert "set --from to angular" in caught.value.worded({"layout": "--from"})


def test_option_error_template_keeps_other_braces():
    exc = OptionError("sky_{face}.hdr: {layout} unknown, {size} too", layout="the layout", size="size")
    assert str(exc) == "sky_{face}.hdr: the layout unknown, size too"
    assert exc.worded({"size": "--size"}) == "sky_{face}.hdr: the layout unknown, --size too"
    assert exc.option == "layout"
    with pytest.raises(TypeError):
        OptionError("no option named")


def test_sub_range_maps_clamps_and_passes_messages():
    assert sub_range(None, 0.2, 0.6) is None
    log = []
    stage = sub_range(lambda f, m: log.append((f, m)), 0.2, 0.6)
    stage(0.0, "start")
    stage(0.5, "half")
    stage(1.0)
    stage(2.0, "past the end")  # clamped: a stage never reports beyond its range
    stage(-1.0, "before")
    assert [m for _, m in log] == ["start", "half", "", "past the end", "before"]
    np.testing.assert_allclose([f for f, _ in log], [0.2, 0.4, 0.6, 0.6, 0.2])
    # nested stages compose
    inner = sub_range(sub_range(lambda f, m: log.append((f, m)), 0.5, 1.0), 0.0, 0.5)
    inner(1.0, "nested")
    assert log[-1] == (pytest.approx(0.75), "nested")
