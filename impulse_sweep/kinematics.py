"""Forward and inverse kinematics of the arm's tip pose (x, y, phi), and its Jacobian."""

from typing import Literal

import numpy as np

from .arm import YANG3R, Arm
from .core import kinematics as core

ELBOW_SIGN = {"up": 1.0, "down": -1.0}


def forward_kinematics(q, arm: Arm = YANG3R) -> np.ndarray:
    """Tip pose (x m, y m, phi rad) (3,) of relative joint angles q (3,) in rad."""
    q = np.asarray(q, dtype=float)
    return np.array(core.tip_pose(*arm.length, *q))


def jacobian(q, arm: Arm = YANG3R) -> np.ndarray:
    """Jacobian J(q) (3, 3): rows x, y, phi; d(pose)/dq (eq. 23)."""
    out = np.empty((3, 3))
    core.jacobian_into(*arm.length, np.asarray(q, dtype=float), out)
    return out


def inverse_kinematics(
    x: float, y: float, phi: float, arm: Arm = YANG3R, elbow: Literal["up", "down"] = "up"
) -> np.ndarray:
    """Joint angles q (3,) in rad that put the tip at (x m, y m, phi rad).

    elbow "up" gives q2 < 0, "down" q2 > 0. Raises ValueError if the pose is out of reach or
    singular (|sin q2| < 1e-6).
    """
    if elbow not in ELBOW_SIGN:
        raise ValueError(f"elbow: expected 'up' or 'down', got {elbow!r}")
    q1, q2, q3, ok = core.inverse_kinematics(*arm.length, x, y, phi, ELBOW_SIGN[elbow])
    if not ok:
        raise ValueError(f"pose ({x}, {y}, {phi}) is out of reach or singular for this arm")
    return np.array([q1, q2, q3])
