"""The plants: one right-hand side per plant variant, and the RK4 step over lanes.

The rigid arm (eq. 19) is today's only plant; its right-hand side is
`dynamics.accelerations_lanes`. A plant variant with more state (a flexible joint, a drive)
adds its right-hand side here and declares its state size in `layout`.
"""

import numpy as np

from .dynamics import N_COEFFICIENTS, accelerations_lanes, rigid_coefficients
from .jit import jit


@jit
def rk4_lanes(P, S, E, C, h, X, D):
    """One classic RK4 step of every lane, in place on the rigid states S (6, n).

    P (N_COEFFICIENTS, n): each lane's plant (`dynamics.rigid_coefficients`); E (5, n): joint
    torques and tip force, constant over the step; C (3, n): damping; h (n,): step; X (6, n)
    and D (4, 6, n): scratch for the stage states and derivatives.
    """
    n = S.shape[1]
    accelerations_lanes(P, S, E, C, D[0])
    for stage, weight in ((1, 0.5), (2, 0.5), (3, 1.0)):
        for j in range(6):
            for i in range(n):
                X[j, i] = S[j, i] + weight * h[i] * D[stage - 1, j, i]
        accelerations_lanes(P, X, E, C, D[stage])
    for j in range(6):
        for i in range(n):
            S[j, i] += h[i] / 6.0 * (D[0, j, i] + 2.0 * (D[1, j, i] + D[2, j, i]) + D[3, j, i])


@jit
def rk4_step(k, state, h, tau1, tau2, tau3, c1, c2, c3, fx, fy):
    """One RK4 step of one arm (constants k), a single lane of `rk4_lanes`.

    state = (q1..3, qd1..3); returns the new state as a tuple.
    """
    K = np.empty((1, k.shape[0]))
    K[0] = k
    P = np.empty((N_COEFFICIENTS, 1))
    rigid_coefficients(K, P)
    S = np.empty((6, 1))
    for j in range(6):
        S[j, 0] = state[j]
    E = np.array([[tau1], [tau2], [tau3], [fx], [fy]])
    C = np.array([[c1], [c2], [c3]])
    rk4_lanes(P, S, E, C, np.array([h]), np.empty((6, 1)), np.empty((4, 6, 1)))
    return S[0, 0], S[1, 0], S[2, 0], S[3, 0], S[4, 0], S[5, 0]
