"""Mirror balls: one view with its blind spot, two views 90° apart, cropping, the CLI."""

from __future__ import annotations

import math

import numpy as np
import pytest

from relightviewer.cli import main
from relightviewer.errors import InputError, ShapeMismatchError
from relightviewer.imageio import read_image, write_image
from relightviewer.probe import layouts as L
from relightviewer.probe.mirrorball import ball_quality, combine_mirrorballs, crop_ball, mirrorball_probe
from relightviewer.probe.rotation import rotate_directions, rotation_matrix

N = 192
H = 48
_BLOBS = np.array([[0.3, 0.8, -0.5], [-0.9, 0.1, 0.2], [0.2, -0.3, 0.9], [0.0, 0.2, -1.0], [0.5, 0.0, 0.8]])


def field(d: np.ndarray) -> np.ndarray:
    """A smooth sky on the sphere (no lat-long pole artefacts): a gradient plus soft blobs."""
    d = d / np.linalg.norm(d, axis=-1, keepdims=True)
    base = 1.0 + 0.5 * d[..., 1:2] * np.array([1.0, 0.8, 0.6])
    for k, c in enumerate(_BLOBS / np.linalg.norm(_BLOBS, axis=-1, keepdims=True)):
        cos = d @ c
        base = base + (2.0 + k) * np.exp((cos - 1.0) / 0.03)[..., None] * np.array([1.0, 0.7 + 0.1 * k, 0.5])
    return base.astype(np.float32)


def ball_view(angle: float = 0.0) -> np.ndarray:
    """The ball photographed by a camera standing ``angle`` degrees to the right of +Z."""
    d, inside = L.disk_directions("mirrorball", N)
    img = field(rotate_directions(d, rotation_matrix(angle, 0, 0)))
    img[~inside] = 0.0
    return img


def _damage(ball):
    """Camera reflection at the centre and a dull rim, as on a real ball."""
    yy, xx = np.mgrid[0:N, 0:N]
    r = np.hypot(xx + 0.5 - N / 2, yy + 0.5 - N / 2) / (N / 2)
    out = ball.copy()
    out[r < 0.08] = 0.02
    out[(r > 0.96) & (r <= 1.0)] *= 0.3
    return out


def test_one_view_blind_spot_reported_and_masked():
    ll, w, rep = mirrorball_probe(_damage(ball_view()), H)
    truth = field(L.latlong_directions(H))
    rel = np.abs(ll - truth).mean(-1) / truth.mean(-1)
    good = w > 0.99
    assert np.median(rel[good]) < 0.01 and np.quantile(rel[good], 0.95) < 0.05
    # the masked cone is the one behind the ball, of the documented size
    d = L.latlong_directions(H)
    assert np.all(d[w <= 0][:, 2] < -math.cos(math.radians(31)))
    cone = (1 - math.cos(math.radians(30))) / 2
    assert rep.blind_fraction == pytest.approx(cone, rel=0.15)
    assert "poorly sampled" in rep.summary()
    # the damaged rim is inside the mask: the masked error is large, so the mask is needed
    assert np.median(rel[w <= 0]) > 5 * np.median(rel[good])
    black, _, _ = mirrorball_probe(ball_view(), H, fill="black")
    assert np.all(black[w <= 0] == 0) and np.all(black[good] > 0)


def test_two_views_fill_blind_spot_and_remove_camera():
    a = _damage(ball_view(0.0))
    b = _damage(ball_view(90.0)) * np.float32([1.25, 1.1, 0.9])  # exposure / white balance change
    ll, w, rep = combine_mirrorballs(a, b, 90.0, H)
    truth = field(L.latlong_directions(H))
    rel = np.abs(ll - truth).mean(-1) / truth.mean(-1)
    assert rep.blind_fraction == 0.0 and np.all(w > 0)
    assert np.allclose(rep.gains[1], [1 / 1.25, 1 / 1.1, 1 / 0.9], rtol=0.02)
    d = L.latlong_directions(H)
    behind_a = d[..., 2] < -0.9
    camera_a = d[..., 2] > 0.98
    print(f"two views: median {np.median(rel):.4f}, behind A {np.median(rel[behind_a]):.4f}, "
          f"camera A {np.median(rel[camera_a]):.4f}, max {rel.max():.3f}")  # fmt: skip
    assert np.median(rel) < 0.01
    assert np.quantile(rel, 0.99) < 0.06
    assert np.median(rel[behind_a]) < 0.02 and np.median(rel[camera_a]) < 0.02
    # one view alone is much worse in A's blind spot and at the camera
    one, _, _ = mirrorball_probe(a, H)
    rel1 = np.abs(one - truth).mean(-1) / truth.mean(-1)
    assert np.median(rel1[behind_a]) > 5 * np.median(rel[behind_a])
    assert np.median(rel1[camera_a]) > 5 * np.median(rel[camera_a])


def test_quality_weights():
    d = np.array([[0, 0, 1.0], [0, 0, -1.0], [1.0, 0, 0]])
    w = ball_quality(d, (0, 0, 1), 30, 10)
    assert w[0] == 0 and w[1] == 0 and w[2] == 1


def test_crop_ball_matches_crop():
    ball = ball_view()
    photo = np.zeros((300, 400, 3), np.float32)
    photo[50 : 50 + N, 120 : 120 + N] = ball
    crop = crop_ball(photo, 120 + N / 2 - 0.5, 50 + N / 2 - 0.5, N / 2, N)
    assert np.allclose(crop, ball, atol=1e-5)


def test_bad_inputs():
    with pytest.raises(ShapeMismatchError):
        mirrorball_probe(np.ones((10, 12, 3)))
    with pytest.raises(InputError):
        combine_mirrorballs(ball_view(), ball_view(), angle=5)
    with pytest.raises(InputError):
        mirrorball_probe(ball_view(), fill="grey")


def test_bad_pixels_name_the_view_and_each_view_is_scanned_once(monkeypatch):
    import relightviewer.validate as V

    bad = ball_view(90.0)
    bad[3, 4, 0] = np.inf
    with pytest.raises(InputError, match=r"second mirror ball: 1 non-finite value \(NaN or inf\)"):
        combine_mirrorballs(ball_view(), bad)
    with pytest.raises(InputError, match="ball photo: 1 non-finite value"):
        crop_ball(bad, 8.0, 8.0, 4.0)
    scans = []
    real = V._count_nonfinite
    monkeypatch.setattr(V, "_count_nonfinite", lambda a: scans.append(a.shape) or real(a))
    combine_mirrorballs(ball_view(), ball_view(90.0), height=8)
    assert scans == [(N, N, 3), (N, N, 3)]


def test_real_chrome_ball_crop(shared_data):
    """A real (tiny, LDR) chrome-ball crop from the MIT multi-illumination scene converts."""
    ball = read_image(shared_data / "multilight" / "everett_kitchen2" / "everett_kitchen2" / "probes" /
                      "dir_0_chrome32.jpg")  # fmt: skip
    ll, w, rep = mirrorball_probe(ball, 16)
    assert ll.shape == (16, 32, 3) and np.isfinite(ll).all() and ll.max() > 0
    assert 0.03 < rep.blind_fraction < 0.12


def test_cli_mirrorball(tmp_path, capsys):
    write_image(tmp_path / "a.exr", ball_view(0.0))
    write_image(tmp_path / "b.exr", ball_view(90.0))
    out = tmp_path / "p.exr"
    assert main(["probe", "mirrorball", str(tmp_path / "a.exr"), "-o", str(out), "--size", "24",
                 "--weight-out", str(tmp_path / "w.png")]) == 0  # fmt: skip
    assert read_image(out).shape == (24, 48, 3) and read_image(tmp_path / "w.png").min() == 0
    assert "poorly sampled" in capsys.readouterr().out
    assert main(["probe", "mirrorball", str(tmp_path / "a.exr"), str(tmp_path / "b.exr"), "-o", str(out), "-q"]) == 0
    assert main(["probe", "mirrorball", str(tmp_path / "a.exr"), "-o", str(tmp_path / "a.exr")]) == 2
    write_image(tmp_path / "wide.exr", np.ones((10, 20, 3), np.float32))
    assert main(["probe", "mirrorball", str(tmp_path / "wide.exr"), "-o", str(out)]) == 2
