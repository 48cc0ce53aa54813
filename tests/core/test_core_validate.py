"""relightviewer.validate: the one dtype / shape / NaN-inf policy of the numeric API."""

import warnings

import numpy as np
import pytest

from relightviewer import validate as V
from relightviewer.errors import InputError, ShapeMismatchError


def image(h=4, w=8, c=3, dtype=np.float32):
    return (np.arange(h * w * c).reshape(h, w, c) % 7).astype(dtype)


# -- dtype policy ----------------------------------------------------------------------------------


def test_float32_is_kept_without_a_copy():
    a = image()
    assert V.check_image(a) is a
    assert V.check_probe(a, "latlong") is a
    assert V.check_latlong(a, dtype=None) is a


def test_float16_is_promoted_to_float32():
    a = image(dtype=np.float16)
    for out in (V.check_image(a), V.check_probe(a, "latlong"), V.check_latlong(a, dtype=None), V.as_float(a)):
        assert out.dtype == np.float32
        np.testing.assert_array_equal(out, a.astype(np.float32))


def test_float64_becomes_float32_by_default_and_is_kept_for_accumulating_callers():
    a = image(dtype=np.float64) + 1e-9
    assert V.check_image(a).dtype == np.float32
    assert V.check_probe(a, "latlong").dtype == np.float32
    kept = V.check_latlong(a, dtype=None)
    assert kept is a  # no copy, full precision
    assert V.check_image(image(), dtype=np.float64).dtype == np.float64


@pytest.mark.parametrize("dtype", [np.uint8, np.uint16, np.int32, np.int64])
def test_integers_are_accepted_as_values_not_rescaled(dtype):
    a = (image() * 30).astype(dtype)  # up to 180
    for out in (V.check_image(a), V.check_probe(a, "latlong"), V.check_latlong(a, dtype=None)):
        assert out.dtype == np.float32
        np.testing.assert_array_equal(out, a.astype(np.float32))  # 180 stays 180
    assert V.check_image(a, dtype=np.float64).dtype == np.float64
    assert V.count_nonfinite(a) == 0


@pytest.mark.parametrize(
    "bad, word",
    [
        (np.ones((4, 8, 3), bool), "bool"),
        (np.ones((4, 8, 3), np.complex64), "complex"),
        (np.full((4, 8, 3), None, object), "object"),
        (np.full((4, 8, 3), "x"), "text"),
    ],
)
def test_bool_complex_object_and_text_are_refused_naming_the_input(bad, word):
    for check in (
        lambda: V.check_image(bad, "photo 'wall'"),
        lambda: V.check_probe(bad, "latlong", "photo 'wall'"),
        lambda: V.check_latlong(bad, "photo 'wall'"),
        lambda: V.check_array(bad, "photo 'wall'"),
    ):
        with pytest.raises(InputError, match=rf"photo 'wall' must hold real numbers .*{word}"):
            check()


def test_ragged_lists_are_an_input_error():
    with pytest.raises(InputError, match="rectangular"):
        V.as_float([[1.0, 2.0], [3.0]], "grid")


# -- shapes ----------------------------------------------------------------------------------------


@pytest.mark.parametrize("shape", [(4, 8), (4, 8, 2), (4, 8, 5), (2, 4, 8, 3)])
def test_images_must_be_rgb(shape):
    with pytest.raises(ShapeMismatchError, match=r"texture must be an \(H, W, 3\) image, got shape"):
        V.check_image(np.ones(shape, np.float32), "texture")


def test_alpha_is_dropped():
    rgba = np.ones((4, 8, 4), np.float32)
    rgba[..., 3] = np.nan  # alpha is not radiance: not scanned either
    out = V.check_image(rgba)
    assert out.shape == (4, 8, 3) and np.all(out == 1)
    assert V.check_probe(rgba, "latlong").shape == (4, 8, 3)
    assert V.check_cube(np.ones((6, 2, 2, 4)), "cube").shape == (6, 2, 2, 3)


@pytest.mark.parametrize(
    "layout, shape, size",
    [
        ("latlong", (8, 16, 3), 8),
        ("angular", (5, 5, 3), 5),
        ("mirrorball", (6, 6, 4), 6),
        ("cube", (6, 4, 4, 3), 4),
        ("faces", (6, 4, 4, 3), 4),
        ("cross-h", (12, 16, 3), 4),
        ("cross-v", (16, 12, 3), 4),
        ("strip", (24, 4, 3), 4),
    ],
)
def test_probe_sizes(layout, shape, size):
    assert V.probe_size(shape, layout) == size
    assert V.check_probe(np.zeros(shape, np.float32), layout).shape == shape[:-1] + (3,)


@pytest.mark.parametrize(
    "layout, shape, words",
    [
        ("latlong", (8, 12, 3), r"probe B must be a lat-long \(H, 2H, 3\) array"),
        ("cube", (8, 16, 3), r"probe B must be a cube \(6, N, N, 3\) array"),
        ("cube", (6, 4, 5, 3), "cube"),
        ("angular", (4, 5, 3), "square angular"),
        ("cross-h", (12, 15, 3), "4N wide and 3N high"),
        ("strip", (8, 16, 3), "1N wide and 6N high"),
        ("latlong", (8, 16), "lat-long"),
        ("latlong", (6, 4, 4, 3), "probe B must be a lat-long"),
    ],
)
def test_wrong_probe_shapes_name_the_input_and_the_layout(layout, shape, words):
    with pytest.raises(ShapeMismatchError, match=words):
        V.check_probe(np.zeros(shape, np.float32), layout, "probe B")


def test_unknown_layouts():
    with pytest.raises(InputError, match="unknown probe layout 'dodecahedron'; use one of latlong"):
        V.check_probe(np.zeros((4, 8, 3)), "dodecahedron")
    with pytest.raises(InputError, match="blend layout 'angular'; use one of latlong, cube"):
        V.check_layout("angular", ("latlong", "cube"), "blend layout")
    assert V.PROBE_LAYOUTS == ("latlong", "angular", "mirrorball", "cube", "faces", "cross-h", "cross-v", "strip")


def test_latlong_width_rule():
    odd = np.ones((4, 6, 3), np.float32)
    assert V.check_latlong(odd).shape == (4, 6, 3)  # the diffuse sums take any width
    with pytest.raises(ShapeMismatchError, match=r"\(H, 2H, 3\)"):
        V.check_latlong(odd, two_to_one=True)
    with pytest.raises(ShapeMismatchError, match=r"probe must be a lat-long \(H, W, 3\) array"):
        V.check_latlong(np.ones((4, 6)))


@pytest.mark.parametrize(
    "check",
    [
        lambda a: V.check_image(a, "thing"),
        lambda a: V.check_latlong(a, "thing"),
        lambda a: V.check_probe(a, "latlong", "thing"),
        lambda a: V.check_array(a, "thing"),
    ],
)
def test_empty_arrays_are_refused(check):
    with pytest.raises(InputError, match=r"thing is empty \(shape \(0, 0, 3\)\)"):
        check(np.zeros((0, 0, 3), np.float32))


def test_empty_cube_and_allow_empty():
    with pytest.raises(InputError, match="empty"):
        V.check_cube(np.zeros((6, 0, 0, 3)))
    assert V.check_array(np.zeros((0, 3)), allow_empty=True).shape == (0, 3)
    with pytest.raises(ShapeMismatchError, match="2-D"):
        V.check_array(np.zeros((2, 2, 2)), "gx", ndim=2)


# -- non-finite values -----------------------------------------------------------------------------


@pytest.mark.parametrize("bad_value", [np.nan, np.inf, -np.inf])
def test_nan_and_inf_raise_with_the_count(bad_value):
    a = image()
    a[0, 0, 0] = a[1, 2, 1] = bad_value
    for check in (
        lambda: V.check_image(a, "probe 'park'"),
        lambda: V.check_probe(a, "latlong", "probe 'park'"),
        lambda: V.check_latlong(a, "probe 'park'"),
        lambda: V.check_array(a, "probe 'park'"),
        lambda: V.check_finite(a, "probe 'park'"),
    ):
        with pytest.raises(InputError, match=r"^probe 'park': 2 non-finite values \(NaN or inf\)$"):
            check()
    assert V.count_nonfinite(a) == 2


def test_one_bad_value_is_singular_and_float16_inf_counts():
    a = image(dtype=np.float16)
    a[3, 7, 2] = np.inf
    with pytest.raises(InputError, match=r"image: 1 non-finite value \(NaN or inf\)"):
        V.check_image(a)


def test_float64_beyond_float32_range_is_caught_after_conversion():
    a = image(dtype=np.float64)
    a[0, 0, 0] = 1e300  # finite in float64, inf once stored as float32 for upload
    with pytest.raises(InputError, match="1 non-finite value"):
        V.check_image(a)
    assert V.check_latlong(a, dtype=None)[0, 0, 0] == 1e300  # kept as float64: finite


def test_repair_sets_zero_in_a_copy_and_warns_with_the_count():
    a = image()
    a[0, 0] = [np.nan, np.inf, -np.inf]
    with pytest.warns(RuntimeWarning, match=r"texture: 3 non-finite values \(NaN or inf\) set to 0"):
        out = V.check_image(a, "texture", finite="repair")
    assert np.all(out[0, 0] == 0) and np.all(np.isfinite(out))
    np.testing.assert_array_equal(out[1:], a[1:])
    assert np.isnan(a[0, 0, 0])  # the caller's array is untouched


def test_repair_of_a_clean_array_is_silent_and_free():
    a = image()
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert V.check_image(a, finite="repair") is a


def test_allow_does_not_scan(monkeypatch):
    calls = []
    monkeypatch.setattr(V, "_count_nonfinite", lambda arr: calls.append(arr.shape) or 0)
    a = image()
    a[0, 0, 0] = np.nan
    assert V.check_probe(a, "latlong", finite="allow") is a
    assert calls == []
    V.check_probe(image(), "latlong")
    assert calls == [(4, 8, 3)]


def test_unknown_policy_is_a_programming_error():
    with pytest.raises(ValueError, match="finite must be one of"):
        V.check_finite(image(), "x", "ignore")


def test_non_contiguous_views_are_scanned():
    a = np.ones((6, 16, 3), np.float32)
    a[2, 4, 1] = np.nan
    view = a[:, ::2]
    assert not view.flags.c_contiguous
    assert V.count_nonfinite(view) == 1
    assert V.count_nonfinite(a[:, 1::2]) == 0


def test_large_arrays_are_scanned_in_chunks_and_counted_exactly():
    a = np.zeros(3 * (1 << 20) + 5, np.float32)
    a[-1] = np.nan
    a[10] = np.inf
    assert V.count_nonfinite(a) == 2


# -- SH coefficients and scalars -------------------------------------------------------------------


def test_sh_coefficients():
    c = V.check_sh_coeffs(np.ones((9, 3), np.float32))
    assert c.dtype == np.float64 and c.shape == (9, 3)
    for shape in [(8, 3), (9, 2), (9,), (0, 3)]:
        with pytest.raises(ShapeMismatchError, match=r"SH coefficients A must have shape \(\(order \+ 1\)²"):
            V.check_sh_coeffs(np.ones(shape), "SH coefficients A")
    bad = np.ones((4, 3))
    bad[1, 1] = np.nan
    with pytest.raises(InputError, match="SH coefficients: 1 non-finite value"):
        V.check_sh_coeffs(bad)
    with pytest.raises(InputError, match="bool"):
        V.check_sh_coeffs(np.ones((4, 3), bool))


@pytest.mark.parametrize("bad", [-0.1, 1.0001, float("nan"), float("inf"), "0.5", None, True, np.bool_(False)])
def test_weights(bad):
    with pytest.raises(InputError, match=r"blend weight must be a number in \[0, 1\] \(0 = A\), got"):
        V.check_weight(bad, "blend weight", hint=" (0 = A)")


def test_good_numbers():
    assert V.check_weight(np.float32(0.25)) == 0.25
    assert V.check_weight(1) == 1.0 and isinstance(V.check_weight(1), float)
    assert V.check_number(-3, "offset") == -3.0
    assert V.check_number(5, "gain", low=0) == 5.0
    with pytest.raises(InputError, match="gain must be a number >= 0, got -1"):
        V.check_number(-1, "gain", low=0)
    with pytest.raises(InputError, match="offset must be a finite number"):
        V.check_number(float("nan"), "offset")


def test_integers():
    assert V.check_int(np.int64(3), "SH order", low=0) == 3
    for bad, words in [(-1, "non-negative integer"), (2.0, "non-negative integer"), (True, "non-negative")]:
        with pytest.raises(InputError, match=f"SH order must be a {words}"):
            V.check_int(bad, "SH order", low=0)
    with pytest.raises(InputError, match="output size must be a positive integer, not 0"):
        V.check_int(0, "output size", low=1)
    with pytest.raises(InputError, match=r"bins must be an integer in 16\.\.64, not 8"):
        V.check_int(8, "bins", low=16, high=64)


def test_the_module_is_numpy_only():
    import subprocess
    import sys

    code = (
        "import sys, relightviewer.validate; "
        "bad = [m for m in ('scipy', 'moderngl', 'imgui_bundle', 'cv2') if m in sys.modules]; "
        "print(bad); sys.exit(1 if bad else 0)"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert done.returncode == 0, done.stdout + done.stderr
