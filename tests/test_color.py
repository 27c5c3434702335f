"""The sRGB curve: one definition (btfquilt.color), and the compiled copies held to it."""

import numpy as np
import pytest
from tolerances import assert_close

from btfquilt import color
from btfquilt.compress import _kernels

# Negative, the linear segment, both ends of it, the power curve, past 1, past the table (2^16).
VALUES = np.array(
    [-2.0, -0.06, -1e-3, 0.0, 1e-6, 0.0031308, 0.004, 0.04045, 0.05, 0.18, 0.5, 1.0, 3.0, 1e5]
)


def test_the_clipped_forms_are_the_curve_on_zero_to_one():
    x = np.linspace(-0.5, 1.5, 2001, dtype=np.float32)
    c = np.clip(x, 0, 1)
    np.testing.assert_array_equal(color.linear_to_srgb(x), color.srgb_transfer(c))
    np.testing.assert_array_equal(color.srgb_to_linear(x), color.srgb_inverse_transfer(c))
    assert color.srgb_transfer(x).dtype == np.float32
    assert color.srgb_transfer([0.5]).dtype == np.float64


def test_inverse_is_the_inverse():
    assert_close(color.srgb_inverse_transfer(color.srgb_transfer(VALUES)), VALUES, "srgb_float64")


@pytest.mark.parametrize("encode", [True, False])
def test_the_numba_copies_agree_with_color(encode):
    reference = color.srgb_transfer if encode else color.srgb_inverse_transfer
    exact = _kernels._encode_exact if encode else _kernels._decode_exact
    for v in VALUES:
        assert_close(exact(float(v)), float(reference(v)), "srgb_float64")
    # The tabulated curve (and the exact formula past it), float32.
    rng = np.random.default_rng(0)
    x = np.concatenate([VALUES, rng.uniform(-1, 2, 10000), 10.0 ** rng.uniform(-8, 5, 10000)])
    a = x.astype(np.float32)
    _kernels.transfer(a, _kernels.ENCODE if encode else _kernels.DECODE, encode)
    assert_close(a, reference(x.astype(np.float32).astype(np.float64)), "srgb_table")
