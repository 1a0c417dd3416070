"""Shared hypothesis strategies for the model tests (arms, joint angles, joint rates).

Also marks the whole of the model test files `nojit`: with the engine tests marked one by
one, they make the NUMBA_DISABLE_JIT=1 pass of `make test` (the kernels run as Python).
"""

from pathlib import Path

import numpy as np
import pytest
from hypothesis import strategies as st

from impulse_sweep.arm import YANG3R, Arm


def _triple(lo: float, hi: float):
    return st.tuples(*[st.floats(lo, hi, allow_nan=False, allow_infinity=False)] * 3)


@st.composite
def random_arms(draw) -> Arm:
    """Valid arms over a wide but physical range; centroids anywhere on their links."""
    length = draw(_triple(0.05, 2.0))
    fraction = draw(_triple(0.0, 1.0))
    # f * n <= n holds exactly in floating point for 0 <= f <= 1 (rounding is monotonic).
    centroid = tuple(f * n for f, n in zip(fraction, length, strict=True))
    return Arm(
        length=length,
        centroid=centroid,
        mass=draw(_triple(0.1, 20.0)),
        inertia=draw(_triple(1e-3, 5.0)),
        gravity=draw(st.floats(0.0, 20.0)),
    )


# The paper's arm, plus random valid ones.
arms = st.one_of(st.just(YANG3R), random_arms())
joint_angles = _triple(-2 * np.pi, 2 * np.pi).map(np.array)
joint_rates = _triple(-10.0, 10.0).map(np.array)


NOJIT_FILES = {"test_dynamics.py", "test_kinematics.py", "test_registry.py"}


def pytest_collection_modifyitems(items):
    for item in items:
        if Path(str(item.fspath)).name in NOJIT_FILES:
            item.add_marker(pytest.mark.nojit)
