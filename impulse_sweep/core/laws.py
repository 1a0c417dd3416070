"""The controller at a sampling instant: the feedforward and the feedback laws.

Every law reads the desired state d (12,) and the measured state S[:, i] of its lane at t_k.
The impulse law (eq. 20) returns its correction impulse J_k (N m s), which the engine applies
as a rate jump or holds as J_k / Ts; the torque laws return the torque held over
[t_k, t_k+1) (zero-order hold, like eq. 16), and their feedback effort is
(tau_k - tau_ff,k) Ts, so every law's effort sums on the paper's scale of impulse. One
function per law, chosen per lane by the law block's id (layout.LAW_*).

The controller knows the drive (docs/model.md, section 10): its rotors B and friction b enter
the feedforward and computed torque, and a DC motor is commanded the voltage that would give
the torque (`voltage_command`). dk: the lane's drive constants (`plants.drive_constants`).
"""

from .dynamics import inverse_dynamics
from .jit import jit_inline
from .layout import (
    DAMPING,
    DESIRED_Q,
    DESIRED_QD,
    DESIRED_QDD,
    ERROR_SUM,
    KD,
    KI,
    KP,
    OMEGA,
    PAYLOAD_FORCE,
    PAYLOAD_KNOWN,
    POSITION_GAIN,
    ROTOR_INERTIA,
    ZETA,
)
from .plants import DK_B, DK_FRICTION, DK_KE, DK_KT, DK_R, DK_VMAX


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
def drive_feedforward(dk, d, ff1, ff2, ff3):
    """The feedforward with the drive: tau_ff + B qdd_d + b qd_d (B, b reflected)."""
    qd, qdd = DESIRED_QD, DESIRED_QDD
    return (
        ff1 + (dk[DK_B] * d[qdd] + dk[DK_FRICTION] * d[qd]),
        ff2 + (dk[DK_B + 1] * d[qdd + 1] + dk[DK_FRICTION + 1] * d[qd + 1]),
        ff3 + (dk[DK_B + 2] * d[qdd + 2] + dk[DK_FRICTION + 2] * d[qd + 2]),
    )


@jit_inline
def voltage_command(dk, S, i, rate, t1, t2, t3):
    """The DC motors' voltages V = R tau / (n k_t) + k_b n w, clipped to the limit.

    tau: the torque command; w: the motor's link-side rate measured now (state rows `rate`).
    """
    vmax = dk[DK_VMAX]
    v1 = dk[DK_R] * t1 / dk[DK_KT] + dk[DK_KE] * S[rate, i]
    v2 = dk[DK_R + 1] * t2 / dk[DK_KT + 1] + dk[DK_KE + 1] * S[rate + 1, i]
    v3 = dk[DK_R + 2] * t3 / dk[DK_KT + 2] + dk[DK_KE + 2] * S[rate + 2, i]
    return min(max(v1, -vmax), vmax), min(max(v2, -vmax), vmax), min(max(v3, -vmax), vmax)


@jit_inline
def impulse_law(law, i, d, S):
    """Correction impulse J = I_r (e_dot + lambda e) (eqs. 20-22) of lane i; S: plant states."""
    lam = law[POSITION_GAIN, i]
    q, qd = DESIRED_Q, DESIRED_QD
    j1 = law[ROTOR_INERTIA, i] * ((d[qd] - S[3, i]) + lam * (d[q] - S[0, i]))
    j2 = law[ROTOR_INERTIA + 1, i] * ((d[qd + 1] - S[4, i]) + lam * (d[q + 1] - S[1, i]))
    j3 = law[ROTOR_INERTIA + 2, i] * ((d[qd + 2] - S[5, i]) + lam * (d[q + 2] - S[2, i]))
    return j1, j2, j3


@jit_inline
def _pid_joint(law, i, j, d, S, control, ts):
    e = d[DESIRED_Q + j] - S[j, i]
    control[ERROR_SUM + j, i] += e * ts
    e_dot = d[DESIRED_QD + j] - S[3 + j, i]
    return law[KP + j, i] * e + law[KD + j, i] * e_dot + law[KI + j, i] * control[ERROR_SUM + j, i]


@jit_inline
def pid_law(law, i, d, S, control, ts):
    """Feedback torque kp e + kd e_dot + ki s_k of lane i, s_k = sum_m<=k e_m Ts.

    The running sum lives in the controller's memory (control[ERROR_SUM:, i]) and includes
    this sample's error.
    """
    return (
        _pid_joint(law, i, 0, d, S, control, ts),
        _pid_joint(law, i, 1, d, S, control, ts),
        _pid_joint(law, i, 2, d, S, control, ts),
    )


@jit_inline
def _reference_acceleration(law, i, j, d, S):
    w, z = law[OMEGA + j, i], law[ZETA + j, i]
    e, e_dot = d[DESIRED_Q + j] - S[j, i], d[DESIRED_QD + j] - S[3 + j, i]
    return d[DESIRED_QDD + j] + 2.0 * z * w * e_dot + w * w * e


@jit_inline
def computed_torque_law(k, dk, law, loads, i, d, S):
    """tau = (M(q) + diag(B)) a + h(q, qd) + g(q) + (C + b) qd, a = qdd_d + 2 zeta omega e_dot
    + omega^2 e.

    With the controller's model k at the measured state, minus J^T times the payload where it
    is known (the feedforward's rule); B, b the drive's (dk), 0 without one.
    """
    a1 = _reference_acceleration(law, i, 0, d, S)
    a2 = _reference_acceleration(law, i, 1, d, S)
    a3 = _reference_acceleration(law, i, 2, d, S)
    ff_fy = -loads[PAYLOAD_FORCE, i] if loads[PAYLOAD_KNOWN, i] == 1.0 else 0.0
    t1, t2, t3 = inverse_dynamics(
        k, S[0, i], S[1, i], S[2, i], S[3, i], S[4, i], S[5, i], a1, a2, a3, 0.0, ff_fy
    )
    return (
        t1 + loads[DAMPING, i] * S[3, i] + (dk[DK_B] * a1 + dk[DK_FRICTION] * S[3, i]),
        t2 + loads[DAMPING + 1, i] * S[4, i] + (dk[DK_B + 1] * a2 + dk[DK_FRICTION + 1] * S[4, i]),
        t3 + loads[DAMPING + 2, i] * S[5, i] + (dk[DK_B + 2] * a3 + dk[DK_FRICTION + 2] * S[5, i]),
    )
