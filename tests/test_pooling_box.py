"""The compiled box sum of the grid pools (:func:`service.engine.pooling._box_sum_2d`) against
scipy.ndimage.correlate1d with a kernel of ones, mode constant — the implementation it replaced: the same bits
(its summation order is scipy's), on whole grids, channels, strided class sub-lattices, tiny grids narrower than
the box, zeros and huge and tiny magnitudes."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.ndimage import correlate1d

from service.engine.pooling import _box_sum_2d


def _scipy(a: np.ndarray, radius: int) -> np.ndarray:
    w = np.ones(2 * radius + 1)
    out = np.asarray(correlate1d(a, w, axis=0, mode="constant", cval=0.0))
    correlate1d(out, w, axis=1, mode="constant", cval=0.0, output=out)
    return out


@pytest.mark.parametrize(
    "shape", [(37, 29), (64, 50, 3), (1, 1), (2, 7), (5, 1, 2), (3, 4), (130, 97)], ids=lambda s: "x".join(map(str, s))
)
@pytest.mark.parametrize("radius", [1, 2, 3])
def test_box_sum_matches_scipy_bit_for_bit(shape, radius):
    rng = np.random.default_rng(sum(shape) * 7 + radius)
    a = rng.random(shape) * rng.random(shape) ** 8  # a wide range of magnitudes
    a.flat[:: max(1, a.size // 5)] = 0.0
    assert np.array_equal(_box_sum_2d(a, radius), _scipy(a, radius))


def test_box_sum_strided_sublattice_and_extreme_magnitudes():
    rng = np.random.default_rng(3)
    a = rng.random((96, 80)) * 10.0 ** rng.integers(-300, 300, (96, 80))
    sub = a[1::2, ::2]  # a Bayer class sub-lattice: a strided view
    assert np.array_equal(_box_sum_2d(sub, 2), _scipy(sub, 2))
    z = np.zeros((9, 9))
    z[4, 4] = 5e-324  # the smallest subnormal survives; zeros beyond the box stay exactly zero
    out = _box_sum_2d(z, 2)
    assert out[4, 4] == 5e-324 and out[0, 0] == 0.0 and np.count_nonzero(out) == 25
