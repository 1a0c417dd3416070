"""The controller at a sampling instant: the feedforward and the feedback laws.

Every law reads the desired state d (12,) and the measured state of its lane at t_k and
returns its feedback effort as an impulse per joint (N m s): what the paper's contours sum.
The engine applies it (`engine.apply_control`) according to the law's mode. One function per
law, chosen per lane by the law block's id, so a new law is a new function here.
"""

from .dynamics import inverse_dynamics
from .jit import jit_inline
from .layout import (
    DAMPING,
    DESIRED_Q,
    DESIRED_QD,
    DESIRED_QDD,
    PAYLOAD_FORCE,
    PAYLOAD_KNOWN,
    POSITION_GAIN,
    ROTOR_INERTIA,
)


@jit_inline
def feedforward(k, loads, i, d):
    """Computed-torque feedforward (eq. 16) of lane i at the desired state, with its damping.

    k: the controller's model constants of the lane; the payload is compensated only where it
    is known (the paper's premise is that it is not).
    """
    ff_fy = -loads[PAYLOAD_FORCE, i] if loads[PAYLOAD_KNOWN, i] == 1.0 else 0.0
    q, qd, qdd = DESIRED_Q, DESIRED_QD, DESIRED_QDD
    ff1, ff2, ff3 = inverse_dynamics(
        k, d[q], d[q + 1], d[q + 2], d[qd], d[qd + 1], d[qd + 2],
        d[qdd], d[qdd + 1], d[qdd + 2], 0.0, ff_fy,
    )  # fmt: skip
    ff1 += loads[DAMPING, i] * d[qd]
    ff2 += loads[DAMPING + 1, i] * d[qd + 1]
    ff3 += loads[DAMPING + 2, i] * d[qd + 2]
    return ff1, ff2, ff3


@jit_inline
def impulse_law(law, i, d, S):
    """Correction impulse J = I_r (e_dot + lambda e) (eqs. 20-22) of lane i; S: plant states."""
    lam = law[POSITION_GAIN, i]
    q, qd = DESIRED_Q, DESIRED_QD
    j1 = law[ROTOR_INERTIA, i] * ((d[qd] - S[3, i]) + lam * (d[q] - S[0, i]))
    j2 = law[ROTOR_INERTIA + 1, i] * ((d[qd + 1] - S[4, i]) + lam * (d[q + 1] - S[1, i]))
    j3 = law[ROTOR_INERTIA + 2, i] * ((d[qd + 2] - S[5, i]) + lam * (d[q + 2] - S[2, i]))
    return j1, j2, j3
