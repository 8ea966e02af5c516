"""Today's numbers stay today's numbers: the engine against ``tests/data/golden.npz``.

See ``tests/golden.py`` for what is recorded and how to regenerate it (only for a change
that is meant to alter numbers).
"""

from __future__ import annotations

import golden
import numpy as np
import pytest

#: Relative to the largest entry of each array (matrices mix entries of very different size).
TOL = 1e-12
#: Looser bounds, each with its reason. The numpy reference kernel now evaluates the same
#: pointwise integrands as the compiled one (``ddbsc.assembly.integrands``) instead of its
#: own arithmetic; on the batch's 10 steps round-off grows to about 1e-11, the level at
#: which the two kernels already disagreed when the numbers were recorded (1.1e-11).
LOOSER = {"sim/batch/numpy": 5e-11}


@pytest.fixture(scope="module")
def numbers():
    return golden.compute()


@pytest.fixture(scope="module")
def recorded():
    with np.load(golden.PATH) as data:
        return {k: data[k] for k in data.files}


def test_same_keys(numbers, recorded):
    assert sorted(numbers) == sorted(recorded)


@pytest.mark.parametrize("group", ["asm", "assemble", "sim", "static", "scene", "validation"])
def test_numbers_unchanged(numbers, recorded, group):
    keys = [k for k in recorded if k.split("/")[0] == group]
    assert keys
    bad = []
    for key in keys:
        now, then = numbers[key], recorded[key]
        scale = max(float(np.max(np.abs(then), initial=0.0)), 1e-300)
        if now.shape != then.shape:
            bad.append(f"{key}: shape {now.shape} != {then.shape}")
        elif not np.max(np.abs(now - then), initial=0.0) <= LOOSER.get(key, TOL) * scale:
            err = float(np.max(np.abs(now - then)) / scale)
            bad.append(f"{key}: relative difference {err:.3g}")
    assert not bad, "\n".join(bad[:20])
