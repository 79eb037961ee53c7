"""jerkpost.postproc.geometry.blends: the Fresnel integrals of the clothoid blend."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
from scipy.special import fresnel

from jerkpost.postproc.geometry import blends


def test_fresnel_series_is_scipys_to_rounding_on_the_whole_unit_interval_and_beyond():
    x = np.concatenate([np.linspace(-1.0, 1.0, 20001), [0.0, 1e-300, 1e-8, 1.0 - 1e-16]])
    s, c = blends._fresnel(x)
    s_ref, c_ref = fresnel(x)
    np.testing.assert_allclose(s, s_ref, rtol=1e-15, atol=4e-16)
    np.testing.assert_allclose(c, c_ref, rtol=1e-15, atol=4e-16)
    far = np.array([-3.0, 1.5, 7.0])  # outside the series' range: scipy's own
    np.testing.assert_array_equal(np.stack(blends._fresnel(far)), np.stack(fresnel(far)))


def test_a_clothoid_blend_does_not_import_scipy_special():
    code = ("import sys\nfrom jerkpost.postproc.geometry import blends\nimport numpy as np\n"
            "blends.SHAPE['clothoid'].points(2.0, np.linspace(0, 1, 9))\n"
            "blends.SHAPE['clothoid'].depth_ratio(np.array([0.5, 3.0]))\n"
            "print('scipy.special' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "False"
