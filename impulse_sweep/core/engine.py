"""The case loop: sampled computed-torque feedforward plus impulse feedback (Fig. 1).

`simulate` runs one case from its parameter row and fills caller-allocated outputs;
`simulate_many` runs a block of rows. Every case takes the same code path whatever block it
lands in, so results are bit-identical for any chunking.
"""

import numpy as np

from .dynamics import (
    arm_constants,
    impulse_response,
    inverse_dynamics,
    joint_accelerations,
)
from .jit import jit
from .kinematics import desired_state, tip_pose
from .layout import (
    CORRECTION_IMPULSE,
    DAMPING,
    DISTURBANCE_FORCE,
    DISTURBANCE_STEP,
    DISTURBANCE_TORQUE,
    DIVERGENCE_RATE,
    FEEDFORWARD_IMPULSE,
    FINAL_ERR,
    IMPULSE_HOLD,
    IMPULSE_MODE,
    IMPULSE_RATIO,
    LENGTH,
    N_SAMPLES,
    N_SUB,
    PAYLOAD_FORCE,
    PAYLOAD_KNOWN,
    PEAK_ERR,
    POSITION_GAIN,
    RMS_ERR,
    ROTOR_INERTIA,
    SAMPLING_TIME,
    STATUS_DIVERGED,
    STATUS_OK,
    TOTAL_IMPULSE,
)


@jit
def path_failure(params):
    """Index of the first sample whose desired pose is unreachable or singular, else -1."""
    desired = np.empty(12)
    for k in range(int(params[N_SAMPLES]) + 1):
        if not desired_state(params, k * params[SAMPLING_TIME], desired):
            return k
    return -1


@jit
def rk4_step(k, state, h, tau1, tau2, tau3, c1, c2, c3, fx, fy):
    """One classic RK4 step of the damped plant (eq. 19) with constant tau and tip force."""
    q1, q2, q3, w1, w2, w3 = state
    a1, a2, a3 = joint_accelerations(
        k, q1, q2, q3, w1, w2, w3, tau1 - c1 * w1, tau2 - c2 * w2, tau3 - c3 * w3, fx, fy
    )
    hh = 0.5 * h
    p1, p2, p3, v1, v2, v3 = (
        q1 + hh * w1,
        q2 + hh * w2,
        q3 + hh * w3,
        w1 + hh * a1,
        w2 + hh * a2,
        w3 + hh * a3,
    )  # noqa: E501
    b1, b2, b3 = joint_accelerations(
        k, p1, p2, p3, v1, v2, v3, tau1 - c1 * v1, tau2 - c2 * v2, tau3 - c3 * v3, fx, fy
    )
    r1, r2, r3, u1, u2, u3 = (
        q1 + hh * v1,
        q2 + hh * v2,
        q3 + hh * v3,
        w1 + hh * b1,
        w2 + hh * b2,
        w3 + hh * b3,
    )  # noqa: E501
    e1, e2, e3 = joint_accelerations(
        k, r1, r2, r3, u1, u2, u3, tau1 - c1 * u1, tau2 - c2 * u2, tau3 - c3 * u3, fx, fy
    )
    s1, s2, s3, z1, z2, z3 = (
        q1 + h * u1,
        q2 + h * u2,
        q3 + h * u3,
        w1 + h * e1,
        w2 + h * e2,
        w3 + h * e3,
    )  # noqa: E501
    f1, f2, f3 = joint_accelerations(
        k, s1, s2, s3, z1, z2, z3, tau1 - c1 * z1, tau2 - c2 * z2, tau3 - c3 * z3, fx, fy
    )
    h6 = h / 6.0
    return (
        q1 + h6 * (w1 + 2.0 * (v1 + u1) + z1),
        q2 + h6 * (w2 + 2.0 * (v2 + u2) + z2),
        q3 + h6 * (w3 + 2.0 * (v3 + u3) + z3),
        w1 + h6 * (a1 + 2.0 * (b1 + e1) + f1),
        w2 + h6 * (a2 + 2.0 * (b2 + e2) + f2),
        w3 + h6 * (a3 + 2.0 * (b3 + e3) + f3),
    )


@jit
def simulate(params, metrics, trajectory):
    """Run one case; fill metrics (N_METRICS,) and, if it has rows, trajectory (N+1, 25).

    Returns STATUS_OK, or STATUS_DIVERGED (metrics NaN) when the state turns non-finite or a
    joint rate exceeds DIVERGENCE_RATE after a sampling interval.
    """
    k = arm_constants(params)
    l1, l2, l3 = params[LENGTH], params[LENGTH + 1], params[LENGTH + 2]
    n_samples = int(params[N_SAMPLES])
    n_sub = int(params[N_SUB])
    ts = params[SAMPLING_TIME]
    h = ts / n_sub
    disturbance_step = params[DISTURBANCE_STEP]
    ir = params[ROTOR_INERTIA : ROTOR_INERTIA + 3]
    lam = params[POSITION_GAIN]
    hold = params[IMPULSE_MODE] == IMPULSE_HOLD
    c = params[DAMPING : DAMPING + 3]
    weight = params[PAYLOAD_FORCE]
    ff_fy = -weight if params[PAYLOAD_KNOWN] == 1.0 else 0.0
    tau_dist = params[DISTURBANCE_TORQUE : DISTURBANCE_TORQUE + 3]
    f_dist = params[DISTURBANCE_FORCE : DISTURBANCE_FORCE + 2]
    record = trajectory.shape[0] > 0

    desired = np.empty(12)
    desired_state(params, 0.0, desired)
    state = (desired[3], desired[4], desired[5], desired[6], desired[7], desired[8])
    metrics[:] = 0.0
    status = STATUS_OK
    for step in range(n_samples + 1):
        desired_state(params, step * ts, desired)
        q1, q2, q3, w1, w2, w3 = state
        x, y, phi = tip_pose(l1, l2, l3, q1, q2, q3)
        for i, actual in enumerate((x, y, phi)):
            err = abs(desired[i] - actual)
            metrics[PEAK_ERR + i] = max(metrics[PEAK_ERR + i], err)
            metrics[RMS_ERR + i] += err * err
            metrics[FINAL_ERR + i] = err
        if record:
            row = trajectory[step]
            row[0] = step * ts
            row[1], row[2], row[3] = x, y, phi
            row[4:7] = desired[0:3]
            row[7], row[8], row[9] = q1, q2, q3
            row[10:13] = desired[3:6]
            row[13], row[14], row[15] = w1, w2, w3
            row[16:19] = desired[6:9]
            row[19:25] = np.nan
        if step == n_samples:
            break

        # Primary controller, eq. 16, on the desired state; zero-order hold over the interval.
        ff1, ff2, ff3 = inverse_dynamics(
            k, desired[3], desired[4], desired[5], desired[6], desired[7], desired[8],
            desired[9], desired[10], desired[11], 0.0, ff_fy,
        )  # fmt: skip
        ff1 += c[0] * desired[6]
        ff2 += c[1] * desired[7]
        ff3 += c[2] * desired[8]
        # Impulse feedback, eqs. 20-22.
        j1 = ir[0] * ((desired[6] - w1) + lam * (desired[3] - q1))
        j2 = ir[1] * ((desired[7] - w2) + lam * (desired[4] - q2))
        j3 = ir[2] * ((desired[8] - w3) + lam * (desired[5] - q3))
        for i, (ff, jk) in enumerate(((ff1, j1), (ff2, j2), (ff3, j3))):
            metrics[CORRECTION_IMPULSE + i] += abs(jk)
            metrics[FEEDFORWARD_IMPULSE + i] += abs(ff) * ts
        if record:
            trajectory[step, 19], trajectory[step, 20], trajectory[step, 21] = ff1, ff2, ff3
            trajectory[step, 22], trajectory[step, 23], trajectory[step, 24] = j1, j2, j3

        if hold:
            tau1, tau2, tau3 = ff1 + j1 / ts, ff2 + j2 / ts, ff3 + j3 / ts
        else:
            dw1, dw2, dw3 = impulse_response(k, q1, q2, q3, j1, j2, j3)
            state = (q1, q2, q3, w1 + dw1, w2 + dw2, w3 + dw3)
            tau1, tau2, tau3 = ff1, ff2, ff3
        for sub in range(n_sub):
            fx, fy = 0.0, -weight
            t1, t2, t3 = tau1, tau2, tau3
            if step * n_sub + sub >= disturbance_step:
                fx += f_dist[0]
                fy += f_dist[1]
                t1 += tau_dist[0]
                t2 += tau_dist[1]
                t3 += tau_dist[2]
            state = rk4_step(k, state, h, t1, t2, t3, c[0], c[1], c[2], fx, fy)

        if not _bounded(state):
            status = STATUS_DIVERGED
            if record:
                trajectory[step + 1 :] = np.nan
            break

    if status == STATUS_DIVERGED:
        metrics[:] = np.nan
        return status
    for i in range(3):
        metrics[RMS_ERR + i] = np.sqrt(metrics[RMS_ERR + i] / (n_samples + 1))
        metrics[CORRECTION_IMPULSE + 3] += metrics[CORRECTION_IMPULSE + i]
        metrics[FEEDFORWARD_IMPULSE + 3] += metrics[FEEDFORWARD_IMPULSE + i]
    correction = metrics[CORRECTION_IMPULSE + 3]
    metrics[TOTAL_IMPULSE] = correction + metrics[FEEDFORWARD_IMPULSE + 3]
    metrics[IMPULSE_RATIO] = correction / metrics[TOTAL_IMPULSE]
    return status


@jit
def _bounded(state):
    for i in range(6):
        if not np.isfinite(state[i]):
            return False
    return abs(state[3]) <= DIVERGENCE_RATE and (
        abs(state[4]) <= DIVERGENCE_RATE and abs(state[5]) <= DIVERGENCE_RATE
    )


@jit
def simulate_many(params, metrics, status):
    """Run each row of params (n, N_PARAMS); fill metrics (n, N_METRICS) and status (n,)."""
    no_trajectory = np.empty((0, 25))
    for i in range(params.shape[0]):
        status[i] = simulate(params[i], metrics[i], no_trajectory)
