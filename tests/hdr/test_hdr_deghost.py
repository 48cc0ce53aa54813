"""Deghosting: an object that moved between exposures is merged as the reference exposure saw it."""

from __future__ import annotations

import numpy as np
import pytest

from relightviewer.errors import InputError
from relightviewer.hdr import merge_exposures
from relightviewer.hdr.synthetic import bracket_times, make_stack


def _scene(seed: int = 1) -> np.ndarray:
    rng = np.random.default_rng(seed)
    yy, xx = np.mgrid[0:96, 0:128]
    base = 0.05 * 2.0 ** (6.0 * xx / 127.0)  # 6 stops left to right
    return np.repeat(base[..., None], 3, axis=2) * (0.8 + 0.4 * rng.random((96, 128, 1)))


def _ghosted_stack():
    """Five exposures 1 stop apart; in the longest a person in dark clothes (a fifth of the
    background) stands where the others see the background (rows 16-31, columns 8-19: the dark
    end, which the longest exposure exposes best, so the plain merge takes mostly the person)."""
    radiance = _scene()
    times = bracket_times(radiance, 5, 1.0)
    stack = make_stack(radiance, times, "gamma", seed=3)
    person = radiance.copy()
    person[16:32, 8:20] *= 0.2
    moved = make_stack(person, times, "gamma", seed=3)
    longest = int(np.argmax(times))
    stack.codes[longest] = moved.codes[longest]
    return stack, radiance, (slice(16, 32), slice(8, 20))


def _rel_error(a, b):
    return np.abs(a - b).sum(axis=-1) / b.sum(axis=-1)


@pytest.mark.parametrize("weights, ghost_error", [("hat", 0.2), ("noise", 0.04)])
def test_a_moved_object_is_taken_out_and_the_rest_is_unchanged(weights, ghost_error):
    """Hat weights trust the longest exposure's person fully (27 % off there); the default noise
    weights, estimated leave-one-out from the stack, already trust it less (~5 %)."""
    stack, truth, box = _ghosted_stack()
    plain = merge_exposures(stack.codes, stack.times, response=stack.true, weights=weights)
    clean = merge_exposures(stack.codes, stack.times, response=stack.true, weights=weights, deghost=1.0)
    assert plain.ghosted is None and clean.ghosted is not None
    e_plain, e_clean = _rel_error(plain.radiance, truth), _rel_error(clean.radiance, truth)
    assert np.median(e_plain[box]) > ghost_error  # the ghost: the person blended in
    assert np.median(e_clean[box]) < min(0.05, 0.8 * np.median(e_plain[box]))
    outside = np.ones(truth.shape[:2], bool)
    outside[box] = False
    np.testing.assert_allclose(np.median(e_clean[outside]), np.median(e_plain[outside]), rtol=0.02)
    assert 16 * 12 <= clean.ghosted <= 16 * 12 + 0.01 * outside.sum()  # the person, few false alarms
    assert "deghosted" in clean.summary() and "deghosted" not in plain.summary()


def test_a_static_bracket_is_left_alone():
    radiance = _scene(2)
    stack = make_stack(radiance, bracket_times(radiance, 5, 1.0), "gamma", seed=4)
    plain = merge_exposures(stack.codes, stack.times, response=stack.true)
    clean = merge_exposures(stack.codes, stack.times, response=stack.true, deghost=1.0)
    assert clean.ghosted <= 0.01 * radiance.shape[0] * radiance.shape[1]
    assert np.median(_rel_error(clean.radiance, plain.radiance)) < 1e-6


@pytest.mark.parametrize("bad", [0.0, -1.0, float("nan"), float("inf")])
def test_deghost_needs_a_positive_number_of_stops(bad):
    stack, _, _ = _ghosted_stack()
    with pytest.raises(InputError, match="deghost"):
        merge_exposures(stack.codes, stack.times, response=stack.true, deghost=bad)


def test_hdr_merge_deghost_on_the_command_line(tmp_path, capsys):
    from relightviewer.cli import main
    from relightviewer.hdr.synthetic import write_stack
    from relightviewer.imageio import read_image

    stack, truth, box = _ghosted_stack()
    files = write_stack(tmp_path, stack)
    times = tmp_path / "image_list.txt"
    pngs = [str(f) for f in files if f.suffix == ".png"]
    out = tmp_path / "clean.exr"
    assert main(["hdr", "merge", *pngs, "--times", str(times), "--weights", "hat", "--deghost", "-q",
                 "-o", str(out)]) == 0  # fmt: skip
    said = capsys.readouterr().out
    assert "deghosted" in said
    merged = read_image(out).astype(np.float64)
    outside = np.ones(truth.shape[:2], bool)
    outside[box] = False
    scale = np.median(truth[outside]) / np.median(merged[outside])  # the merge is relative: one scale
    assert np.median(_rel_error(merged[box] * scale, truth[box])) < 0.1
    before = tmp_path / "before.exr"  # a bare --deghost written before the images
    assert main(["hdr", "merge", "--deghost", *pngs, "--times", str(times), "--weights", "hat", "-q",
                 "-o", str(before)]) == 0  # fmt: skip
    np.testing.assert_array_equal(read_image(before), read_image(out))
    capsys.readouterr()
    for bad in ("0", "-2", "nan", "20", "lots"):
        assert main(["hdr", "merge", *pngs, "--times", str(times), "--deghost", bad, "-q",
                     "-o", str(tmp_path / "bad.exr")]) == 2  # fmt: skip
        assert "--deghost" in capsys.readouterr().err
    assert not (tmp_path / "bad.exr").exists()
