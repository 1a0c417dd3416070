"""Joint-space dynamics of the arm (eqs. 1-19): M(q), h(q, qd), g(q) and forward dynamics.

Thin NumPy wrappers over the jitted closed forms in `impulse_sweep.core.dynamics`.
"""

import numpy as np

from .arm import YANG3R, Arm
from .core import dynamics as core


def _constants(arm: Arm) -> np.ndarray:
    return core.arm_constants(arm.as_array()[:, None], 0)  # a one-lane arm block


def _vector(name: str, value) -> np.ndarray:
    out = np.asarray(value, dtype=float)
    if out.shape != (3,):
        raise ValueError(f"{name}: expected shape (3,), got {out.shape}")
    return out


def mass_matrix(q, arm: Arm = YANG3R) -> np.ndarray:
    """Inertia matrix M(q) (3, 3) in kg m^2 (eq. 5); q (3,) relative joint angles (rad)."""
    out = np.empty((3, 3))
    core.mass_matrix_into(_constants(arm), _vector("q", q), out)
    return out


def bias_torques(q, qd, arm: Arm = YANG3R) -> np.ndarray:
    """Coriolis and centrifugal torques h(q, qd) (3,) in N m (eq. 10), no gravity."""
    k = _constants(arm)
    k[core.GRAV] = 0.0
    q, qd = _vector("q", q), _vector("qd", qd)
    return np.array(core.inverse_dynamics(k, *q, *qd, 0.0, 0.0, 0.0, 0.0, 0.0))


def gravity_torques(q, arm: Arm = YANG3R) -> np.ndarray:
    """Gravity torques g(q) (3,) in N m: the torques that hold the arm still."""
    q = _vector("q", q)
    return np.array(core.inverse_dynamics(_constants(arm), *q, *np.zeros(6), 0.0, 0.0))


def forward_dynamics(q, qd, tau, arm: Arm = YANG3R) -> np.ndarray:
    """Joint accelerations qdd (3,) in rad/s^2 under joint torques tau (eq. 19).

    No damping, no payload: M(q) qdd + h(q, qd) + g(q) = tau.
    """
    q, qd, tau = _vector("q", q), _vector("qd", qd), _vector("tau", tau)
    return np.array(core.joint_accelerations(_constants(arm), *q, *qd, *tau, 0.0, 0.0))
