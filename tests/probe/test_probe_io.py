"""Probe files: layout detection, six-face files, envmap tags, the `probe convert` CLI."""

from __future__ import annotations

import numpy as np
import pytest

from relightviewer.cli import main
from relightviewer.errors import FormatError, InputError, ShapeMismatchError
from relightviewer.imageio import read_image_info, write_image
from relightviewer.probe.convert import convert_probe, layout_shape
from relightviewer.probe.imf_envmap import strip_from_imf, strip_to_imf
from relightviewer.probe.io import detect_layout, face_paths, read_probe, write_probe


@pytest.mark.parametrize(
    "shape, layout",
    [((64, 128), "latlong"), ((96, 16), "strip"), ((48, 64), "cross-h"), ((64, 48), "cross-v"), ((1, 2), "latlong")],
)
def test_detect_layout_from_aspect(shape, layout):
    assert detect_layout(shape) == layout


def test_detect_square_by_name_or_refuse():
    assert detect_layout((64, 64), path="grace_probe.hdr") == "angular"
    assert detect_layout((64, 64), path="chrome_ball_2.exr") == "mirrorball"
    with pytest.raises(InputError, match="angular map or a mirror ball"):
        detect_layout((64, 64), path="square.hdr")
    with pytest.raises(InputError, match="cannot tell"):
        detect_layout((50, 70), path="odd.hdr")


def test_envmap_attribute_wins_and_is_checked():
    assert detect_layout((96, 16), {"envmap": "cube"}) == "strip"
    assert detect_layout((64, 128), {"envmap": "latlong"}) == "latlong"
    with pytest.raises(FormatError):
        detect_layout((64, 64), {"envmap": "latlong"}, path="x.exr")


def test_read_kerner_strip(shared_data):
    image, layout = read_probe(shared_data / "cubemaps" / "KernerEnvCube.exr")
    assert layout == "strip" and image.shape == (1536, 256, 3)


def test_exr_round_trip_tags_envmap(tmp_path):
    ll = np.random.default_rng(0).random((16, 32, 3), dtype=np.float32) * 100
    strip = convert_probe(ll, "latlong", "strip", size=8)
    write_probe(tmp_path / "s.exr", strip, "strip", openexr_envmap=True)
    assert read_image_info(tmp_path / "s.exr")[1]["envmap"] == "cube"
    back, layout = read_probe(tmp_path / "s.exr")
    raw = read_image_info(tmp_path / "s.exr")[0]
    np.testing.assert_array_equal(raw, strip_to_imf(strip))  # written on OpenEXR's envmap grid
    assert layout == "strip" and np.array_equal(back, strip_from_imf(raw))  # and read back from it
    write_probe(tmp_path / "l.exr", ll, "latlong", openexr_envmap=True)
    assert read_image_info(tmp_path / "l.exr")[1]["envmap"] == "latlong"
    write_probe(tmp_path / "u.exr", ll, "latlong")  # not asked: this project's grid, untagged
    assert read_image_info(tmp_path / "u.exr")[1]["envmap"] is None
    assert np.array_equal(read_probe(tmp_path / "u.exr")[0], ll)


def test_six_face_files(tmp_path):
    cube = np.random.default_rng(2).random((6, 8, 8, 3), dtype=np.float32)
    written = write_probe(tmp_path / "sky.exr", cube, "faces")
    assert [p.name for p in written] == [f"sky_{s}.exr" for s in ("px", "nx", "py", "ny", "pz", "nz")]
    for source in (tmp_path / "sky_nz.exr", tmp_path / "sky.exr", str(tmp_path / "sky_{face}.exr"), tmp_path, written):
        got, layout = read_probe(source)
        assert layout == "faces" and np.array_equal(got, cube), source
    assert face_paths("a/b-PX.hdr")[1].name == "b-NX.hdr"


def test_faces_must_agree(tmp_path):
    for i, s in enumerate(("px", "nx", "py", "ny", "pz", "nz")):
        write_image(tmp_path / f"f_{s}.exr", np.ones((8 if i else 4, 8, 3), np.float32))
    with pytest.raises(ShapeMismatchError, match="f_px.exr|f_nx.exr"):
        read_probe(tmp_path / "f_px.exr")


def test_given_layout_is_checked(tmp_path):
    write_image(tmp_path / "x.exr", np.ones((16, 32, 3), np.float32))
    with pytest.raises(ShapeMismatchError, match="x.exr"):
        read_probe(tmp_path / "x.exr", "angular")
    with pytest.raises(InputError):
        read_probe(tmp_path / "x.exr", "dodecahedron")


def test_cli_convert(tmp_path, capsys):
    ll = np.random.default_rng(3).random((32, 64, 3), dtype=np.float32)
    src = tmp_path / "in.exr"
    write_image(src, ll)
    out = tmp_path / "cross.exr"
    assert main(["probe", "convert", str(src), "--to", "cross-v", "--size", "8", "-o", str(out), "-q"]) == 0
    img, layout = read_probe(out)
    assert layout == "cross-v" and img.shape == layout_shape("cross-v", 8)
    # and back, through faces, rotated
    assert main(["probe", "convert", str(out), "--to", "faces", "-o", str(tmp_path / "f.exr"), "-q"]) == 0
    ang = tmp_path / "a.exr"
    rc = main(["probe", "convert", str(tmp_path / "f_px.exr"), "--to", "angular", "-o", str(ang), "--rotate", "10,0,0"])
    assert rc == 0 and read_probe(ang, "angular")[0].shape == (32, 32, 3)
    assert "angular" in capsys.readouterr().out


def test_cli_errors(tmp_path, capsys):
    src = tmp_path / "in.exr"
    write_image(src, np.ones((8, 8, 3), np.float32))
    assert main(["probe", "convert", str(src), "--to", "latlong", "-o", str(tmp_path / "o.exr")]) == 2
    assert "--from" in capsys.readouterr().err
    args = ["probe", "convert", str(src), "--from", "angular", "--to", "angular", "-o", str(src)]
    assert main(args) == 2
    assert "overwrite" in capsys.readouterr().err
    args = ["probe", "convert", str(src), "--from", "angular", "--to", "latlong", "-o", str(tmp_path / "o.hdr")]
    assert main([*args, "--rotate", "x"]) == 2
    assert main(["probe", "convert", str(tmp_path / "missing.hdr"), "--to", "latlong", "-o", "o.hdr"]) == 2
