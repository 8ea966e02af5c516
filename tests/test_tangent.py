"""The exact tangent stiffness ``H = d(K(p) p)/dp`` and what is built on it.

The pointwise Hessian of ``Lambda = sum_J lambda_J . D_J s`` (generated with sympy by
``tools/generate_tangent.py``) against complex steps through the jets of
``ddbsc.assembly.integrands`` (an independent derivation).
"""

from __future__ import annotations

import numpy as np
import pytest

from ddbsc.assembly import integrands as I

#: (u-order, v-order) of the lambda pairs, in the order of ``lambda_hessian``'s ``lam``.
ORDERS = ((0, 0), (1, 0), (0, 1), (2, 0), (1, 1), (0, 2))


def gradient_of_lambda(d, v, lam):
    """``d Lambda / dX`` (12,) from the jets: ``sum_J lambda_J . row_J``."""
    shape = d.shape[2:]
    a0 = np.zeros((6, 2, 3) + shape, dtype=d.dtype)
    a1 = np.zeros_like(a0)
    I.point_coefficients(I.u_factors(d), v, a0, a1)
    g = np.zeros((12,) + shape, dtype=d.dtype)
    for k, (a, b) in enumerate(ORDERS):
        for r in range(2):
            for i in range(a + 2):
                for c in range(3):
                    g[3 * i + c] += lam[2 * k + r] * I.derivative_row(a0, a1, a, b, r, i, c)
    return g


def random_jet(rng, fat: bool):
    d = 0.5 * rng.standard_normal((4, 3))
    angle = rng.uniform(-np.pi, np.pi)
    d[1, :2] = rng.uniform(0.5, 2.0) * np.array([np.cos(angle), np.sin(angle)])
    d[0, 2] = rng.uniform(0.05, 0.6)
    speed = np.hypot(*d[1, :2])
    d[1, 2] = rng.uniform(-1, 1) * (0.9 if fat else 0.1) * speed
    return d


@pytest.mark.parametrize("fat", [False, True])
@pytest.mark.parametrize("seed", range(6))
def test_generated_hessian_equals_complex_steps_through_the_jets(seed, fat):
    rng = np.random.default_rng(seed)
    d, v, lam = random_jet(rng, fat), rng.uniform(-1, 1), rng.standard_normal(12)
    step = 1e-30
    want = np.zeros((12, 12))
    for m in range(12):
        dc = d.astype(complex)
        dc[m // 3, m % 3] += 1j * step
        want[:, m] = gradient_of_lambda(dc, v, lam).imag / step
    got = np.zeros((12, 12))
    I.lambda_hessian(d, v, lam, got)
    scale = np.abs(want).max()
    assert np.abs(got - want).max() <= 1e-12 * scale
    assert np.abs(got - got.T).max() <= 1e-14 * scale
    # the skeleton position enters s linearly: no second derivatives there
    assert not got[:2].any() and not got[:, :2].any()
