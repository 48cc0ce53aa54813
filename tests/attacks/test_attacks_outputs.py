"""Attack corpus, part 3 (issue 14 leftovers; the 8-bit and KTX2 outputs of #16/#17): outputs that
cannot be written are refused before any work, and a command that fails leaves no file and no
folder behind (:meth:`Arena.assert_clean` sees folders too).

Each case is ``(id, argv, match)`` as in part 1: ``{name}`` is an arena file, ``{d}`` the arena.
"""

from __future__ import annotations

import numpy as np
import pytest
from attack_harness import Arena, attack_inprocess
from attack_harness import expand_argv as _argv

P = "{probe.hdr}"
LONG = "n" * 300

CASES = [
    # an unknown output suffix costs no work (probe diffuse computed the map first)
    ("diffuse-unknown-suffix", ["probe", "diffuse", P, "-o", "{d}/x.xyz"], "unknown output format"),
    ("diffuse-faces-unknown-suffix", ["probe", "diffuse", P, "--to", "faces", "-o", "{d}/x.xyz"],
     "unknown output format"),
    # reflectance: an illumination folder that cannot be made is refused before any work (it was made
    # half-way, after the whole estimate, and left behind)
    ("reflectance-illum-dir-name-too-long", ["reflectance", "{photo.png}", "{exp_1.png}", "-o", "{d}/r.exr",
                                             "--illumination-dir", "{d}/new/" + LONG + "/x"],
     "cannot create the folder"),
    # tone-mapping options of 8-bit outputs
    ("convert-tonemap-unknown", ["probe", "convert", P, "--to", "latlong", "-o", "{d}/c.png", "--tonemap", "filmic"],
     "--tonemap"),
    ("convert-exposure-nan", ["probe", "convert", P, "--to", "latlong", "-o", "{d}/c.png", "--exposure", "nan"],
     "--exposure"),
    ("diffuse-exposure-huge", ["probe", "diffuse", P, "-o", "{d}/d.png", "--exposure", "1e9"], "--exposure"),
    ("blend-gamma-zero", ["probe", "blend", P, P, "-w", "0.5", "-o", "{d}/b.png", "--gamma", "0"], "--gamma"),
    ("mirrorball-gamma-text", ["probe", "mirrorball", "{ball.png}", "-o", "{d}/m.png", "--gamma", "two"], "--gamma"),
    ("glossy-tonemap-unknown", ["probe", "glossy", P, "-o", "{d}/g.png", "--tonemap", "x"], "--tonemap"),
    ("stitch-exposure-inf", ["probe", "stitch", "{fish.png}", "{fish.png}", "-o", "{d}/s.png", "--exposure", "inf"],
     "--exposure"),
    # KTX2 cubes from probe glossy
    ("glossy-ktx2-not-power-of-two", ["probe", "glossy", P, "-o", "{d}/g.ktx2", "--size", "48"], "power of two"),
    ("glossy-ktx2-too-small", ["probe", "glossy", P, "-o", "{d}/g.ktx2", "--size", "4"], "too small"),
    ("glossy-ktx2-roughness-decreasing", ["probe", "glossy", P, "-o", "{d}/g.ktx2", "--roughness", "0.9,0.3"],
     "increase"),
    ("glossy-ktx2-layout", ["probe", "glossy", P, "-o", "{d}/g.ktx2", "--to", "strip"], "cube map"),
    ("glossy-ktx2-missing-folder", ["probe", "glossy", P, "-o", "{d}/nodir/g.ktx2"], "does not exist"),
    ("glossy-ktx2-over-input", ["probe", "glossy", "{cube.ktx2}", "-o", "{cube.ktx2}"], "overwrite an input"),
]


@pytest.fixture(scope="module")
def arena(tmp_path_factory):
    a = Arena(tmp_path_factory.mktemp("arena"))
    a.add("cube.ktx2", b"\xabKTX 20\xbb\r\n\x1a\n" + bytes(68))
    return a


@pytest.mark.parametrize("name, argv, match", CASES, ids=[c[0] for c in CASES])
def test_output_attack_is_refused_cleanly(arena, capsys, name, argv, match):
    outcome = attack_inprocess(_argv(arena, argv), capsys)
    arena.assert_clean(outcome, match)


def test_reflectance_failing_late_leaves_no_illumination_folder(arena, capsys, monkeypatch):
    """A failure while the illumination images are written (here: the second one holds NaN, which
    is never written) removes the folders the command made, with the files already written."""
    from relightviewer.intrinsic.weiss2001 import ReflectanceResult

    real = ReflectanceResult.illumination

    def poisoned(self, index):
        image = real(self, index)
        return np.full_like(image, np.nan) if index == 1 else image

    monkeypatch.setattr(ReflectanceResult, "illumination", poisoned)
    outcome = attack_inprocess(["reflectance", arena / "photo.png", arena / "exp_1.png", "-o", arena.root / "r.exr",
                                "--illumination-dir", arena.root / "made" / "illum"], capsys)  # fmt: skip
    arena.assert_clean(outcome, "NaN or infinite", late=True)
    assert not (arena.root / "made").exists()


def test_reflectance_keeps_a_folder_that_existed(arena, capsys, monkeypatch, tmp_path):
    """Only folders the command made are removed: an existing (empty) one stays."""
    from relightviewer.intrinsic.weiss2001 import ReflectanceResult

    (arena.root / "mine").mkdir()
    arena.snapshot()
    monkeypatch.setattr(ReflectanceResult, "illumination", lambda self, index: np.full((24, 32, 3), np.inf))
    outcome = attack_inprocess(["reflectance", arena / "photo.png", arena / "exp_1.png", "-o", arena.root / "r.exr",
                                "--illumination-dir", arena.root / "mine"], capsys)  # fmt: skip
    arena.assert_clean(outcome, "NaN or infinite", late=True)
    assert (arena.root / "mine").is_dir()
