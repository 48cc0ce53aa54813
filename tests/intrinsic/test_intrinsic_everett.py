"""Weiss on a real 25-light sequence (MIT multi-illumination everett_kitchen2, 93x62 JPEGs).

Light-dependent structure is measured as the mean over the 25 lights of the L1 norm of the
log-gradients of the illumination images ``I_t / J`` that an estimate ``J`` leaves:

    S(J) = mean_t ( mean |d/dx log(I_t / J)| + mean |d/dy log(I_t / J)| ).

An estimate that kept one light's shadows and highlights (e.g. ``J = I_k``) pushes them, inverted,
into every other illumination image; a reflectance that contains only what all lights share
leaves the illumination images smooth.  (It is the sparse-prior objective of Weiss 2001.)
"""

import numpy as np
import pytest

from relightviewer.imageio import read_image
from relightviewer.intrinsic import estimate_reflectance
from relightviewer.intrinsic.linearize import srgb_to_linear

N_LIGHTS = 25


@pytest.fixture(scope="module")
def kitchen(shared_data):
    folder = shared_data / "multilight" / "everett_kitchen2" / "everett_kitchen2"
    files = [folder / f"dir_{i}_mip6.jpg" for i in range(N_LIGHTS)]
    if not all(f.is_file() for f in files):
        pytest.skip(f"everett_kitchen2 images not found in {folder}")
    return [srgb_to_linear(read_image(f)) for f in files]


def light_structure(images, estimate):
    lj = np.log(np.maximum(estimate.astype(np.float64), 1e-4))
    vals = []
    for im in images:
        ll = np.log(np.maximum(im.astype(np.float64), 1e-4)) - lj
        vals.append(np.abs(np.diff(ll, axis=1)).mean() + np.abs(np.diff(ll, axis=0)).mean())
    return float(np.mean(vals))


def test_reflectance_is_finite_and_multiplies_back(kitchen):
    res = estimate_reflectance(kitchen, saturation=1.0)
    r = res.reflectance
    assert r.shape == kitchen[0].shape
    assert np.all(np.isfinite(r)) and np.all(r > 0)
    for t in range(N_LIGHTS):
        ill = res.illumination(t)
        assert np.all(np.isfinite(ill))
        np.testing.assert_allclose(ill * r, kitchen[t], rtol=1e-5, atol=1e-7)


def test_less_light_dependent_structure_than_any_input(kitchen):
    r = estimate_reflectance(kitchen, saturation=1.0).reflectance
    s_weiss = light_structure(kitchen, r)
    s_inputs = [light_structure(kitchen, im) for im in kitchen]
    assert s_weiss < min(s_inputs), (s_weiss, min(s_inputs))
    # and than the naive per-pixel median and max
    assert s_weiss < light_structure(kitchen, np.median(np.stack(kitchen), axis=0))
    assert s_weiss < light_structure(kitchen, np.max(np.stack(kitchen), axis=0))
