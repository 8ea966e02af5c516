"""Today's numbers stay today's numbers: the engine against ``tests/data/golden.npz``.

See ``tests/golden.py`` for what is recorded and how to regenerate it (only for a change
that is meant to alter numbers).

Each group is compared to the precision its computation determines, not to the last bit of
the machine that recorded it: another BLAS kernel (``OPENBLAS_CORETYPE``), another numba CPU
target or another thread count sums in another order. The bounds below hold the spread
measured over the OpenBLAS kernels Haswell, Zen, Sandybridge and SkylakeX, the default
kernel, ``NUMBA_CPU_NAME=generic`` and ``NUMBA_NUM_THREADS=1`` with a margin of ten or more.
"""

from __future__ import annotations

from dataclasses import dataclass

import golden
import numpy as np
import pytest


@dataclass(frozen=True)
class Precision:
    """``|now - then| <= rtol * scale + atol`` elementwise, ``scale`` being the largest
    entry of the recorded array (matrices and series mix entries of very different size)."""

    rtol: float
    atol: float = 0.0

    def bound(self, then: np.ndarray) -> float:
        return self.rtol * float(np.max(np.abs(then), initial=0.0)) + self.atol


PRECISION = {
    # Sums of a few hundred Gauss-point products, and quadratic forms of them: about a
    # thousand ulps of the array's largest entry (measured at most 2.7e-14).
    "asm": Precision(3e-13),
    "assemble": Precision(3e-13),
    # Trajectories of 5-15 steps and a Newton solve: each step's solve amplifies the
    # assembly's round-off by the step matrix's condition number (measured at most 9e-12).
    "sim": Precision(1e-10),
    "static": Precision(1e-10),
    "scene": Precision(1e-10),
    # The studies' numbers are dimensionless: relative errors, ratios, fitted orders,
    # energy histories. A relative error is a difference of operands known to round-off,
    # so it is known to an absolute 1e-12 or so (measured), not to its own size: the
    # round-off-sized residuals (a body at rest that must stay at rest, two assemblies that
    # must agree) are held below 3e-11, whatever their recorded value. Fitted orders and
    # histories over hundreds of steps are known to about 1e-10 of their largest entry
    # (measured at most 3.3e-10).
    "validation": Precision(5e-9, atol=3e-11),
}


@pytest.fixture(scope="module")
def numbers():
    return golden.compute()


@pytest.fixture(scope="module")
def recorded():
    with np.load(golden.PATH) as data:
        return {k: data[k] for k in data.files}


def test_same_keys(numbers, recorded):
    assert sorted(numbers) == sorted(recorded)


def differences(numbers: dict, recorded: dict, group: str) -> list[str]:
    """The keys of ``group`` whose numbers moved beyond their precision, with how far."""
    precision = PRECISION[group]
    bad = []
    for key in sorted(k for k in recorded if k.split("/")[0] == group):
        now, then = numbers[key], recorded[key]
        if now.shape != then.shape:
            bad.append(f"{key}: shape {now.shape} != {then.shape}")
            continue
        bound = precision.bound(then)
        excess = np.abs(now - then) - bound
        if not np.all(excess <= 0.0):  # NaN fails too
            i = int(np.nanargmax(np.where(np.isnan(excess), np.inf, excess)))
            bad.append(
                f"{key}: entry {i} moved by {np.abs(now - then).flat[i]:.3g}, "
                f"bound {bound:.3g}"
            )
    return bad


@pytest.mark.parametrize("group", sorted(PRECISION))
def test_numbers_unchanged(numbers, recorded, group):
    assert any(k.split("/")[0] == group for k in recorded)
    bad = differences(numbers, recorded, group)
    assert not bad, "\n".join(bad[:20])


def test_precision_is_not_vacuous(recorded):
    """A change of one part in 1e6 of any recorded array's largest entry (or of 1e-6, for
    arrays of zeros) is caught, in every group."""
    for group in PRECISION:
        keys = [k for k in recorded if k.split("/")[0] == group]
        moved = {k: recorded[k] + 1e-6 * max(np.max(np.abs(recorded[k])), 1.0) for k in keys}
        assert len(differences(moved, recorded, group)) == len(keys), group
