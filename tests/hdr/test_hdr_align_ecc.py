"""Hand-held brackets beyond translation: ECC homographies through OpenCV (#16 item 3)."""

from __future__ import annotations

import numpy as np
import pytest
from hdr_helpers import median_rel_error, scene

from relightviewer.cli import main
from relightviewer.hdr.align_ecc import _ranks, ecc_homographies
from relightviewer.hdr.align_mtb import mtb_shifts
from relightviewer.hdr.synthetic import camera_response
from relightviewer.imageio import read_image

cv2 = pytest.importorskip("cv2")

H, W = 192, 288
TIMES = [1 / 250, 1 / 60, 1 / 15]


def _move(angle_deg, scale, tx, ty, px=0.0, py=0.0):
    """A hand-held camera's motion about the frame centre: rotation, zoom, shift, a little tilt."""
    a = np.deg2rad(angle_deg)
    centre = np.array([[1, 0, W / 2], [0, 1, H / 2], [0, 0, 1]])
    m = np.array([[scale * np.cos(a), -scale * np.sin(a), tx], [scale * np.sin(a), scale * np.cos(a), ty],
                  [px, py, 1]])
    return centre @ m @ np.linalg.inv(centre)


# exposure j shows the scene at MOVES[j] x; the middle exposure (the median time) is the reference
MOVES = [_move(1.5, 1.01, 3, -2, 1e-4), np.eye(3), _move(-1.2, 0.99, -4, 2.5, 0, -1e-4)]


def _photograph(radiance, moves):
    """8-bit gamma exposures of ``radiance`` at TIMES, exposure j seen through ``moves[j]``."""
    key = 0.18 / np.median(radiance * TIMES[1])
    codes = []
    for t, move in zip(TIMES, moves):
        seen = cv2.warpPerspective(radiance.astype(np.float32), move, (W, H),
                                   flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP, borderMode=cv2.BORDER_REFLECT)
        codes.append(np.round(255 * np.clip(camera_response("gamma", seen * t * key), 0, 1)).astype(np.uint8))
    return codes


@pytest.fixture(scope="module")
def handheld(tmp_path_factory):
    from PIL import Image

    folder = tmp_path_factory.mktemp("handheld")
    rng = np.random.default_rng(0)
    texture = cv2.GaussianBlur(rng.random((H, W)).astype(np.float32), (0, 0), 2.0)
    radiance = scene(H, W, seed=4) * np.exp(0.4 * (texture - texture.mean()) / texture.std())[..., None]
    codes = _photograph(radiance, MOVES)
    paths = []
    for k, c in enumerate(codes):
        paths.append(folder / f"hand_{k}.png")
        Image.fromarray(c).save(paths[-1])
    (folder / "list.txt").write_text("".join(f"{p.name} {t}\n" for p, t in zip(paths, TIMES)))
    return folder, paths, codes, radiance


def _errors(found, k, codes):
    """Displacement error (px) of a found homography where exposure ``k`` is usable (not clipped)."""
    yy, xx = np.mgrid[4 : H - 4 : 2, 4 : W - 4 : 2]
    pts = np.stack([xx.ravel(), yy.ravel(), np.ones(xx.size)], axis=1)
    true = pts @ np.linalg.inv(MOVES[k]).T
    true = true[:, :2] / true[:, 2:]
    inside = (true[:, 0] >= 0) & (true[:, 0] < W - 1) & (true[:, 1] >= 0) & (true[:, 1] < H - 1)
    usable = np.zeros(len(pts), bool)
    usable[inside] = _ranks(codes[k])[1][true[inside, 1].astype(int), true[inside, 0].astype(int)] > 0
    got = pts @ found.T
    return np.linalg.norm(got[:, :2] / got[:, 2:] - true, axis=1)[usable]


def test_homographies_beat_translation(handheld):
    _, _, codes, _ = handheld
    found, reference, failed, _ = ecc_homographies(codes, TIMES, mtb_shifts(codes, reference=1))
    assert reference == 1 and failed == [] and np.allclose(found[1], np.eye(3))
    shifts = mtb_shifts(codes, reference=1)
    for k in (0, 2):
        ecc = np.median(_errors(found[k], k, codes))
        dy, dx = shifts[k]
        mtb = np.median(_errors(np.array([[1, 0, -dx], [0, 1, -dy], [0, 0, 1.0]]), k, codes))
        assert ecc < 0.3 and mtb > 3 * ecc, (k, ecc, mtb)


def test_merge_align_homography(handheld, capsys):
    folder, paths, _, radiance = handheld
    args = ["hdr", "merge", *map(str, paths), "--times", str(folder / "list.txt"), "-q"]
    curve = str(folder / "curve.csv")
    assert main([*args, "--align", "homography", "-o", str(folder / "h.hdr"), "--save-response", curve]) == 0
    out = capsys.readouterr().out
    assert "aligned by homographies (blocks, RANSAC, ECC): frame corners moved up to" in out, out
    crop = out.split("cropped to ")[1].split()
    (w, h), (x0, y0) = map(int, crop[0].split("x")), map(int, crop[2].rstrip(";").split(","))
    merged = read_image(folder / "h.hdr")
    assert merged.shape == (h, w, 3) and w > 0.8 * W and h > 0.8 * H
    err_h = median_rel_error(merged, radiance[y0 : y0 + h, x0 : x0 + w])
    args += ["--response", curve]  # the others merge with the same curve (and faster)
    # a bare --align is translation, also before the images (it does not take the first one)
    assert main(["hdr", "merge", "--align", *args[2:], "-o", str(folder / "t.hdr")]) == 0
    out = capsys.readouterr().out
    assert "aligned, shifts" in out
    assert main([*args, "-o", str(folder / "n.hdr")]) == 0
    err_none = median_rel_error(read_image(folder / "n.hdr"), radiance)
    assert err_h < 0.05 and err_none > 2 * err_h, (err_h, err_none)


def test_a_tripod_bracket_stays_put(handheld):
    """No motion: the homographies stay within a tenth of a pixel of the identity (a translation
    model wins the model selection), as on the shipped Taipei stack (0.1 px, moving clouds)."""
    from relightviewer.hdr.align_ecc import corner_motion

    codes = _photograph(handheld[3], [np.eye(3)] * 3)
    found, _, failed, blocks = ecc_homographies(codes, TIMES, mtb_shifts(codes, reference=1))
    assert failed == [] and min(b[1] for k, b in enumerate(blocks) if k != 1) > 20
    assert corner_motion(found, (H, W)).max() < 0.1
