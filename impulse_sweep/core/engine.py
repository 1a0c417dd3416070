"""The case loop: sampled computed-torque feedforward plus impulse feedback (Fig. 1).

Cases run LANES at a time in lockstep, so the RK4 loop, the hot part, is vectorized across
cases (`accelerations_lanes`). `simulate_many` groups rows that share the arm, N and n_sub and
pads a group's last block with copies of its last row; `simulate` runs one case in a block of
copies of itself. Every case therefore takes the same code path whatever block it lands in,
and its results are bit-identical for any chunking, order or job count.
"""

import numpy as np

from .dynamics import accelerations_lanes, arm_constants, impulse_response, inverse_dynamics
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
    N_TRAJECTORY_COLUMNS,
    PATH_FIELDS,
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

# Cases advanced in lockstep. 16 doubles fill four AVX2 or two AVX-512 registers twice over;
# fewer lanes leave LLVM's vectorized loop too short to pay for itself (docs/performance.md).
LANES = 16


@jit
def path_failure(params):
    """Index of the first sample whose desired pose is unreachable or singular, else -1."""
    desired = np.empty(12)
    for k in range(int(params[N_SAMPLES]) + 1):
        if not desired_state(params, k * params[SAMPLING_TIME], desired):
            return k
    return -1


@jit
def rk4_lanes(k, S, E, C, h, X, D):
    """One classic RK4 step of every lane, in place on the states S (6, n) of one arm.

    E (5, n): joint torques and tip force, constant over the step; C (3, n): damping;
    h (n,): step; X (6, n) and D (4, 6, n): scratch for the stage states and derivatives.
    """
    n = S.shape[1]
    accelerations_lanes(k, S, E, C, D[0])
    for stage, weight in ((1, 0.5), (2, 0.5), (3, 1.0)):
        for j in range(6):
            for i in range(n):
                X[j, i] = S[j, i] + weight * h[i] * D[stage - 1, j, i]
        accelerations_lanes(k, X, E, C, D[stage])
    for j in range(6):
        for i in range(n):
            S[j, i] += h[i] / 6.0 * (D[0, j, i] + 2.0 * (D[1, j, i] + D[2, j, i]) + D[3, j, i])


@jit
def rk4_step(k, state, h, tau1, tau2, tau3, c1, c2, c3, fx, fy):
    """One RK4 step of one arm, a single lane of `rk4_lanes`; state = (q1..3, qd1..3)."""
    S = np.empty((6, 1))
    for j in range(6):
        S[j, 0] = state[j]
    E = np.array([[tau1], [tau2], [tau3], [fx], [fy]])
    C = np.array([[c1], [c2], [c3]])
    rk4_lanes(k, S, E, C, np.array([h]), np.empty((6, 1)), np.empty((4, 6, 1)))
    return S[0, 0], S[1, 0], S[2, 0], S[3, 0], S[4, 0], S[5, 0]


@jit
def simulate_lanes(params, metrics, status, trajectory):
    """Run a block of LANES cases in lockstep; they must share the arm, N_SAMPLES and N_SUB.

    params (LANES, N_PARAMS) in; metrics (LANES, N_METRICS) and status (LANES,) out; if
    trajectory (N+1, 25) has rows, lane 0's samples are recorded into it. A lane whose state
    is not finite, or whose joint rate exceeds DIVERGENCE_RATE, after a sampling interval is
    STATUS_DIVERGED and its metrics NaN. Lanes never mix: each is computed with the same
    operations as it would be alone.
    """
    n = params.shape[0]
    n_samples = int(params[0, N_SAMPLES])
    n_sub = int(params[0, N_SUB])
    record = trajectory.shape[0] > 0
    k = arm_constants(params[0])
    ts = params[:, SAMPLING_TIME].copy()
    h = ts / n_sub
    C = np.ascontiguousarray(params[:, DAMPING : DAMPING + 3].T)
    S = np.empty((6, n))  # q1, q2, q3, qd1, qd2, qd3 per lane
    T = np.empty((3, n))  # joint torque held over the sampling interval
    E = np.empty((5, n))  # joint torque and tip force over one substep
    X = np.empty((6, n))
    D = np.empty((4, 6, n))
    desired = np.empty((n, 12))
    alive = np.ones(n, dtype=np.bool_)
    same_path = True  # do all lanes follow one desired motion (path, timing, arm lengths)?
    for i in range(1, n):
        for field in PATH_FIELDS:
            same_path = same_path and params[i, field] == params[0, field]
    for i in range(n):
        desired_state(params[i], 0.0, desired[i])
        S[:, i] = desired[i, 3:9]
    metrics[:] = 0.0
    status[:] = STATUS_OK

    for step in range(n_samples + 1):
        for i in range(n):
            p = params[i]
            d = desired[i]
            if i > 0 and same_path:  # the same inputs give the same bits: compute once
                d[:] = desired[0]
            else:
                desired_state(p, step * ts[i], d)
            pose = tip_pose(p[LENGTH], p[LENGTH + 1], p[LENGTH + 2], S[0, i], S[1, i], S[2, i])
            for j in range(3):
                err = abs(d[j] - pose[j])
                metrics[i, PEAK_ERR + j] = max(metrics[i, PEAK_ERR + j], err)
                metrics[i, RMS_ERR + j] += err * err
                metrics[i, FINAL_ERR + j] = err
            if record and i == 0:
                row = trajectory[step]
                row[0] = step * ts[0]
                row[1], row[2], row[3] = pose
                row[4:7] = d[0:3]
                row[7:10] = S[0:3, 0]
                row[10:13] = d[3:6]
                row[13:16] = S[3:6, 0]
                row[16:19] = d[6:9]
                row[19:25] = np.nan
        if step == n_samples:
            break
        for i in range(n):
            ff_and_impulse = _control(params[i], k, desired[i], S, T, i, metrics[i])
            if record and i == 0:
                for j in range(6):
                    trajectory[step, 19 + j] = ff_and_impulse[j]
        for sub in range(n_sub):
            global_sub = step * n_sub + sub
            for i in range(n):  # the disturbance acts from its first substep on (spec 5)
                p = params[i]
                on = global_sub >= p[DISTURBANCE_STEP]
                for j in range(3):
                    E[j, i] = T[j, i] + (p[DISTURBANCE_TORQUE + j] if on else 0.0)
                E[3, i] = p[DISTURBANCE_FORCE] if on else 0.0
                E[4, i] = (p[DISTURBANCE_FORCE + 1] if on else 0.0) - p[PAYLOAD_FORCE]
            rk4_lanes(k, S, E, C, h, X, D)
        for i in range(n):
            if alive[i] and not _bounded(S[:, i]):
                alive[i] = False
                status[i] = STATUS_DIVERGED
                if record and i == 0:
                    trajectory[step + 1 :] = np.nan
        if not alive.any():
            break

    for i in range(n):
        _finish(metrics[i], n_samples, alive[i])


@jit
def _control(p, k, d, S, T, i, m):
    """Controller of lane i at a sample: feedforward (eq. 16) and impulse (eqs. 20-22).

    Sets the held torque T[:, i], applies an instant impulse to the rates S[3:6, i], adds the
    impulses to the sums in m, and returns (tau_ff, J_k) for recording.
    """
    ff_fy = -p[PAYLOAD_FORCE] if p[PAYLOAD_KNOWN] == 1.0 else 0.0
    ff1, ff2, ff3 = inverse_dynamics(
        k, d[3], d[4], d[5], d[6], d[7], d[8], d[9], d[10], d[11], 0.0, ff_fy
    )
    ff1 += p[DAMPING] * d[6]
    ff2 += p[DAMPING + 1] * d[7]
    ff3 += p[DAMPING + 2] * d[8]
    lam = p[POSITION_GAIN]
    j1 = p[ROTOR_INERTIA] * ((d[6] - S[3, i]) + lam * (d[3] - S[0, i]))
    j2 = p[ROTOR_INERTIA + 1] * ((d[7] - S[4, i]) + lam * (d[4] - S[1, i]))
    j3 = p[ROTOR_INERTIA + 2] * ((d[8] - S[5, i]) + lam * (d[5] - S[2, i]))
    ts = p[SAMPLING_TIME]
    for j, (ff, jk) in enumerate(((ff1, j1), (ff2, j2), (ff3, j3))):
        m[CORRECTION_IMPULSE + j] += abs(jk)
        m[FEEDFORWARD_IMPULSE + j] += abs(ff) * ts
    if p[IMPULSE_MODE] == IMPULSE_HOLD:  # the torque J_k / Ts over the interval
        T[0, i], T[1, i], T[2, i] = ff1 + j1 / ts, ff2 + j2 / ts, ff3 + j3 / ts
    else:  # instant: the rates jump by M^-1 J_k, positions unchanged
        dw1, dw2, dw3 = impulse_response(k, S[0, i], S[1, i], S[2, i], j1, j2, j3)
        S[3, i] += dw1
        S[4, i] += dw2
        S[5, i] += dw3
        T[0, i], T[1, i], T[2, i] = ff1, ff2, ff3
    return ff1, ff2, ff3, j1, j2, j3


@jit
def _finish(m, n_samples, ok):
    if not ok:
        m[:] = np.nan
        return
    for j in range(3):
        m[RMS_ERR + j] = np.sqrt(m[RMS_ERR + j] / (n_samples + 1))
    for first in (CORRECTION_IMPULSE, FEEDFORWARD_IMPULSE):
        m[first + 3] = m[first] + m[first + 1] + m[first + 2]
    correction = m[CORRECTION_IMPULSE + 3]
    m[TOTAL_IMPULSE] = correction + m[FEEDFORWARD_IMPULSE + 3]
    m[IMPULSE_RATIO] = correction / m[TOTAL_IMPULSE]


@jit
def _bounded(state):
    for i in range(6):
        if not np.isfinite(state[i]):
            return False
    return abs(state[3]) <= DIVERGENCE_RATE and (
        abs(state[4]) <= DIVERGENCE_RATE and abs(state[5]) <= DIVERGENCE_RATE
    )


@jit
def simulate(params, metrics, trajectory):
    """Run one case; fill metrics (N_METRICS,) and, if it has rows, trajectory (N+1, 25).

    The case runs as lane 0 of a block of copies of itself, the code path every case takes in
    `simulate_many`, so the results are the same bits. Returns STATUS_OK or STATUS_DIVERGED.
    """
    block = np.empty((LANES, params.shape[0]))
    for i in range(LANES):
        block[i] = params
    out = np.empty((LANES, metrics.shape[0]))
    status = np.empty(LANES, dtype=np.int64)
    simulate_lanes(block, out, status, trajectory)
    metrics[:] = out[0]
    return status[0]


def simulate_many(params, metrics, status):
    """Run each row of params (n, N_PARAMS); fill metrics (n, N_METRICS) and status (n,).

    Rows sharing the arm, N_SAMPLES and N_SUB run LANES at a time; a group's last block is
    padded with copies of its last row, so every case takes the same code path.
    """
    keys = np.column_stack([params[:, LENGTH : LENGTH + 13], params[:, [N_SAMPLES, N_SUB]]])
    order = np.lexsort(keys.T[::-1])  # stable, by the arm first
    ordered = keys[order]
    group = np.concatenate([[0], np.cumsum(np.any(ordered[1:] != ordered[:-1], axis=1))])
    run_blocks(params, order, group, metrics, status)


@jit
def run_blocks(params, order, group, metrics, status):
    """simulate_many's loop: group[r] is the group of row order[r], non-decreasing in r."""
    n = params.shape[0]
    block = np.empty((LANES, params.shape[1]))
    out = np.empty((LANES, metrics.shape[1]))
    codes = np.empty(LANES, dtype=np.int64)
    no_trajectory = np.empty((0, N_TRAJECTORY_COLUMNS))
    start = 0
    while start < n:
        stop = start + 1
        while stop < n and stop - start < LANES and group[stop] == group[start]:
            stop += 1
        for lane in range(LANES):  # pad with copies of the last row: the same code path
            block[lane] = params[order[min(start + lane, stop - 1)]]
        simulate_lanes(block, out, codes, no_trajectory)
        for lane in range(stop - start):
            metrics[order[start + lane]] = out[lane]
            status[order[start + lane]] = codes[lane]
        start = stop
