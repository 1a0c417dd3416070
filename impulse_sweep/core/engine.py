"""The case loop: sampled computed-torque feedforward plus impulse feedback (Fig. 1).

Cases run LANES at a time in lockstep, so the RK4 loop, the hot part, is vectorized across
cases (`dynamics.accelerations_lanes`). Every parameter is per lane (`layout.Blocks`, arrays
shaped (field, lane)), arms included, so any cases can share a block; only what changes the
shape of the loop (N samples, n_sub substeps) keys one. `simulate_many` groups the cases by
those and pads a group's last block with copies of its last case; `simulate` runs one case in
a block of copies of itself. Every case therefore takes the same code path whatever block it
lands in, and its results are bit-identical for any chunking, order or job count.

The caller allocates the plant state, the controller's memory and the scratch
(`Workspace`, from `workspace(n)`); the kernels only fill them.
"""

from collections import namedtuple

import numpy as np

from .dynamics import (
    N_COEFFICIENTS,
    N_CONSTANTS,
    absolute_inertia,
    arm_constants_lanes,
    impulse_response,
    link_trig,
    rigid_coefficients,
)
from .jit import jit, jit_inline
from .kinematics import desired_state, tip_pose
from .laws import computed_torque_law, feedforward, impulse_law, pid_law
from .layout import (
    CONTROL_STATE,
    CORRECTION_IMPULSE,
    DAMPING,
    DESIRED_MOMENTUM,
    DESIRED_POSE,
    DESIRED_Q,
    DESIRED_QD,
    DISTURBANCE_FORCE,
    DISTURBANCE_STEP,
    DISTURBANCE_TORQUE,
    DIVERGENCE_RATE,
    FEEDFORWARD_IMPULSE,
    FINAL_ERR,
    HELD_TORQUE,
    IMPULSE_HOLD,
    IMPULSE_MODE,
    IMPULSE_RATIO,
    IMPULSE_RATIO_PAPER,
    LAW,
    LAW_COMPUTED_TORQUE,
    LAW_IMPULSE,
    LAW_PID,
    LENGTH,
    N_DESIRED,
    N_SAMPLES,
    N_SUB,
    N_TRAJECTORY_COLUMNS,
    PAYLOAD_FORCE,
    PEAK_ERR,
    RIGID_STATE,
    RMS_ERR,
    SAMPLING_TIME,
    STATUS_DIVERGED,
    STATUS_OK,
    TOTAL_IMPULSE,
    TR_IMPULSE,
    TR_POSE,
    TR_POSE_DES,
    TR_Q,
    TR_Q_DES,
    TR_QD,
    TR_QD_DES,
    TR_T,
    TR_TAU_FF,
    Blocks,
)
from .plants import rk4_lanes

# Cases advanced in lockstep. 16 doubles fill four AVX2 or two AVX-512 registers twice over;
# fewer lanes leave LLVM's vectorized loop too short to pay for itself (docs/performance.md).
LANES = 16

# What a block of n lanes works in: the plant state S (q1..3, qd1..3), the controller's
# memory, and scratch (desired states, arm constants, RK4 inputs, stages and derivatives).
Workspace = namedtuple(
    "Workspace", "state control desired model_k plant_k plant_p damping inputs stage derivs"
)


@jit
def workspace(n):
    """A Workspace for blocks of n lanes."""
    return Workspace(
        np.empty((RIGID_STATE, n)),
        np.empty((CONTROL_STATE, n)),
        np.empty((n, N_DESIRED)),
        np.empty((n, N_CONSTANTS)),
        np.empty((n, N_CONSTANTS)),
        np.empty((N_COEFFICIENTS, n)),
        np.empty((3, n)),
        np.empty((5, n)),
        np.empty((RIGID_STATE, n)),
        np.empty((4, RIGID_STATE, n)),
    )


@jit
def path_failure(task, arm, sim, i):
    """Index of the first sample whose desired pose of lane i is unreachable, else -1."""
    desired = np.empty(N_DESIRED)
    for k in range(int(sim[N_SAMPLES, i]) + 1):
        if not desired_state(task, arm, i, k * sim[SAMPLING_TIME, i], desired):
            return k
    return -1


@jit
def _same_path(b):
    """Do all lanes follow one desired motion (task, arm lengths, sampling time)?"""
    n = b.task.shape[1]
    for i in range(1, n):
        for f in range(b.task.shape[0]):
            if b.task[f, i] != b.task[f, 0]:
                return False
        for f in range(LENGTH, LENGTH + 3):
            if b.model[f, i] != b.model[f, 0]:
                return False
        if b.sim[SAMPLING_TIME, i] != b.sim[SAMPLING_TIME, 0]:
            return False
    return True


@jit
def simulate_lanes(b, w, metrics, status, trajectory):
    """Run a block of cases in lockstep; they must share N_SAMPLES and N_SUB.

    b: Blocks of (field, n) arrays; w: a Workspace of n lanes; metrics (n, N_METRICS) and
    status (n,) out; if trajectory (N+1, 25) has rows, lane 0's samples are recorded into it.
    A lane whose state is not finite, or whose joint rate exceeds DIVERGENCE_RATE, after a
    sampling interval is STATUS_DIVERGED and its metrics NaN. Lanes never mix: each is
    computed with the same operations as it would be alone.
    """
    n = b.sim.shape[1]
    n_samples = int(b.sim[N_SAMPLES, 0])
    n_sub = int(b.sim[N_SUB, 0])
    record = trajectory.shape[0] > 0
    arm_constants_lanes(b.model, w.model_k)
    arm_constants_lanes(b.plant, w.plant_k)
    rigid_coefficients(w.plant_k, w.plant_p)
    ts = b.sim[SAMPLING_TIME].copy()
    h = ts / n_sub
    S, C, E = w.state, w.damping, w.inputs
    for j in range(3):
        for i in range(n):
            C[j, i] = b.loads[DAMPING + j, i]
    alive = np.ones(n, dtype=np.bool_)
    same_path = _same_path(b)
    for i in range(n):
        desired_state(b.task, b.model, i, 0.0, w.desired[i])
        for j in range(RIGID_STATE):
            S[j, i] = w.desired[i, DESIRED_Q + j]
    for j in range(w.control.shape[0]):  # held torque and PID error sums start at 0
        for i in range(n):
            w.control[j, i] = 0.0
    metrics[:] = 0.0
    status[:] = STATUS_OK

    for step in range(n_samples + 1):
        for i in range(n):
            d = w.desired[i]
            if i > 0 and same_path:  # the same inputs give the same bits: compute once
                for j in range(N_DESIRED):
                    d[j] = w.desired[0, j]
            else:
                desired_state(b.task, b.model, i, step * ts[i], d)
            _track(b.plant, i, d, S, metrics[i])
        if record:
            _record_state(trajectory[step], step * ts[0], b.plant, w.desired[0], S)
        if step == n_samples:
            break
        d = w.desired[0]
        trig = link_trig(d[DESIRED_Q], d[DESIRED_Q + 1], d[DESIRED_Q + 2])
        for i in range(n):
            d = w.desired[i]
            if i > 0 and not same_path:  # the same desired angles give the same bits
                trig = link_trig(d[DESIRED_Q], d[DESIRED_Q + 1], d[DESIRED_Q + 2])
            ff1, ff2, ff3 = feedforward(w.model_k[i], b.loads, i, d)
            if b.law[LAW, i] == LAW_IMPULSE:
                j1, j2, j3 = impulse_law(b.law, i, d, S)
                _apply(b.law, i, w.plant_k[i], ff1, ff2, ff3, j1, j2, j3, ts[i], S, w.control)
            else:
                j1, j2, j3 = _torque_law(b, w, i, d, ff1, ff2, ff3, ts[i])
            _add_effort(metrics[i], ff1, ff2, ff3, j1, j2, j3, ts[i])
            _add_momentum(metrics[i], w.plant_k[i], d, trig)
            if record and i == 0:
                row = trajectory[step]
                row[TR_TAU_FF], row[TR_TAU_FF + 1], row[TR_TAU_FF + 2] = ff1, ff2, ff3
                row[TR_IMPULSE], row[TR_IMPULSE + 1], row[TR_IMPULSE + 2] = j1, j2, j3
        for sub in range(n_sub):
            _plant_inputs(b.loads, step * n_sub + sub, w.control, E)
            rk4_lanes(w.plant_p, S, E, C, h, w.stage, w.derivs)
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


@jit_inline
def _track(plant, i, d, S, m):
    """Tip error of lane i against the desired pose: the peak, final and RMS sums."""
    pose = tip_pose(
        plant[LENGTH, i], plant[LENGTH + 1, i], plant[LENGTH + 2, i], S[0, i], S[1, i], S[2, i]
    )
    for j in range(3):
        err = abs(d[DESIRED_POSE + j] - pose[j])
        m[PEAK_ERR + j] = max(m[PEAK_ERR + j], err)
        m[RMS_ERR + j] += err * err
        m[FINAL_ERR + j] = err


@jit_inline
def _record_state(row, t, plant, d, S):
    """Lane 0's sample into a trajectory row; the control columns NaN until it acts."""
    row[TR_T] = t
    row[TR_POSE], row[TR_POSE + 1], row[TR_POSE + 2] = tip_pose(
        plant[LENGTH, 0], plant[LENGTH + 1, 0], plant[LENGTH + 2, 0], S[0, 0], S[1, 0], S[2, 0]
    )
    for j in range(3):
        row[TR_POSE_DES + j] = d[DESIRED_POSE + j]
        row[TR_Q + j] = S[j, 0]
        row[TR_Q_DES + j] = d[DESIRED_Q + j]
        row[TR_QD + j] = S[3 + j, 0]
        row[TR_QD_DES + j] = d[DESIRED_QD + j]
        row[TR_TAU_FF + j] = np.nan
        row[TR_IMPULSE + j] = np.nan


@jit_inline
def _add_effort(m, ff1, ff2, ff3, j1, j2, j3, ts):
    """Sum the correction impulse |J_k| and the feedforward impulse |tau_ff| Ts per joint."""
    for j, (ff, jk) in enumerate(((ff1, j1), (ff2, j2), (ff3, j3))):
        m[CORRECTION_IMPULSE + j] += abs(jk)
        m[FEEDFORWARD_IMPULSE + j] += abs(ff) * ts


@jit_inline
def _add_momentum(m, k, d, trig):
    """Sum |M_plant(q_d) qd_d| over the joints at a sampling instant (`desired_momentum`).

    The generalized momentum of the desired motion in the plant: M qd = L^T D(a) ad with the
    absolute rates ad = L qd (core.dynamics); k are the plant's constants of the lane, trig
    `link_trig` of the desired angles.
    """
    qd = DESIRED_QD
    c1, s1, c2, s2, c3, s3 = trig
    (d11, d12, d13, d22, d23, d33), _ = absolute_inertia(k, c1, s1, c2, s2, c3, s3)
    ad1 = d[qd]
    ad2 = ad1 + d[qd + 1]
    ad3 = ad2 + d[qd + 2]
    p1 = d11 * ad1 + d12 * ad2 + d13 * ad3
    p2 = d12 * ad1 + d22 * ad2 + d23 * ad3
    p3 = d13 * ad1 + d23 * ad2 + d33 * ad3
    m[DESIRED_MOMENTUM] += abs(p1 + p2 + p3) + abs(p2 + p3) + abs(p3)


@jit_inline
def _apply(law, i, k, ff1, ff2, ff3, j1, j2, j3, ts, S, control):
    """Act on lane i: hold the torque tau_ff + J / Ts, or jump the rates by M_plant^-1 J."""
    T = HELD_TORQUE
    if law[IMPULSE_MODE, i] == IMPULSE_HOLD:
        control[T, i], control[T + 1, i] = ff1 + j1 / ts, ff2 + j2 / ts
        control[T + 2, i] = ff3 + j3 / ts
    else:  # instant: positions unchanged
        dw1, dw2, dw3 = impulse_response(k, S[0, i], S[1, i], S[2, i], j1, j2, j3)
        S[3, i] += dw1
        S[4, i] += dw2
        S[5, i] += dw3
        control[T, i], control[T + 1, i], control[T + 2, i] = ff1, ff2, ff3


@jit_inline
def _torque_law(b, w, i, d, ff1, ff2, ff3, ts):
    """Hold lane i's torque law's command; return its feedback effort (tau - tau_ff) Ts."""
    law, S, control, T = b.law, w.state, w.control, HELD_TORQUE
    if law[LAW, i] == LAW_PID:
        fb1, fb2, fb3 = pid_law(law, i, d, S, control, ts)
        t1, t2, t3 = ff1 + fb1, ff2 + fb2, ff3 + fb3
    elif law[LAW, i] == LAW_COMPUTED_TORQUE:
        t1, t2, t3 = computed_torque_law(w.model_k[i], law, b.loads, i, d, S)
        fb1, fb2, fb3 = t1 - ff1, t2 - ff2, t3 - ff3
    else:  # LAW_FEEDFORWARD
        t1, t2, t3, fb1, fb2, fb3 = ff1, ff2, ff3, 0.0, 0.0, 0.0
    control[T, i], control[T + 1, i], control[T + 2, i] = t1, t2, t3
    return fb1 * ts, fb2 * ts, fb3 * ts


@jit_inline
def _plant_inputs(loads, global_sub, control, E):
    """Joint torques and tip force over one substep: the held torque, payload, disturbance.

    The disturbance acts from its first substep on (docs/model.md).
    """
    for i in range(E.shape[1]):
        on = global_sub >= loads[DISTURBANCE_STEP, i]
        for j in range(3):
            push = loads[DISTURBANCE_TORQUE + j, i] if on else 0.0
            E[j, i] = control[HELD_TORQUE + j, i] + push
        E[3, i] = loads[DISTURBANCE_FORCE, i] if on else 0.0
        E[4, i] = (loads[DISTURBANCE_FORCE + 1, i] if on else 0.0) - loads[PAYLOAD_FORCE, i]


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
    m[IMPULSE_RATIO_PAPER] = correction / m[DESIRED_MOMENTUM]


@jit
def _bounded(state):
    for i in range(6):
        if not np.isfinite(state[i]):
            return False
    return abs(state[3]) <= DIVERGENCE_RATE and (
        abs(state[4]) <= DIVERGENCE_RATE and abs(state[5]) <= DIVERGENCE_RATE
    )


@jit
def _take(src, columns, dst):
    """dst[:, lane] = src[:, columns[lane]] for every block.

    Element by element: a slice assignment compiles numba's shape-mismatch error path, which
    costs seconds of first-run compile time per array type.
    """
    for block in range(len(src)):
        s, d = src[block], dst[block]
        for lane in range(len(columns)):
            for f in range(s.shape[0]):
                d[f, lane] = s[f, columns[lane]]


@jit
def _new_blocks(like, n):
    """Blocks of n lanes with the fields of `like`."""
    return Blocks(
        np.empty((like.task.shape[0], n)),
        np.empty((like.model.shape[0], n)),
        np.empty((like.plant.shape[0], n)),
        np.empty((like.law.shape[0], n)),
        np.empty((like.loads.shape[0], n)),
        np.empty((like.sim.shape[0], n)),
    )


@jit
def simulate(blocks, metrics, trajectory):
    """Run case 0 of `blocks`; fill metrics (N_METRICS,) and, if it has rows, trajectory.

    The case runs as lane 0 of a block of copies of itself, the code path every case takes in
    `simulate_many`, so the results are the same bits. Returns STATUS_OK or STATUS_DIVERGED.
    """
    block = _new_blocks(blocks, LANES)
    _take(blocks, np.zeros(LANES, dtype=np.int64), block)
    out = np.empty((LANES, metrics.shape[0]))
    status = np.empty(LANES, dtype=np.int64)
    simulate_lanes(block, workspace(LANES), out, status, trajectory)
    for j in range(metrics.shape[0]):
        metrics[j] = out[0, j]
    return status[0]


def simulate_many(blocks, metrics, status):
    """Run every case (lane) of `blocks`; fill metrics (n, N_METRICS) and status (n,).

    Cases sharing N_SAMPLES and N_SUB run LANES at a time; a group's last block is padded with
    copies of its last case, so every case takes the same code path.
    """
    keys = blocks.sim[[N_SAMPLES, N_SUB]]
    order = np.lexsort(keys[::-1])  # stable
    ordered = keys[:, order]
    group = np.concatenate([[0], np.cumsum(np.any(ordered[:, 1:] != ordered[:, :-1], axis=0))])
    run_blocks(blocks, order, group, metrics, status)


@jit
def run_blocks(blocks, order, group, metrics, status):
    """simulate_many's loop: group[r] is the group of case order[r], non-decreasing in r."""
    n = blocks.sim.shape[1]
    block = _new_blocks(blocks, LANES)
    work = workspace(LANES)
    out = np.empty((LANES, metrics.shape[1]))
    codes = np.empty(LANES, dtype=np.int64)
    no_trajectory = np.empty((0, N_TRAJECTORY_COLUMNS))
    columns = np.empty(LANES, dtype=np.int64)
    start = 0
    while start < n:
        stop = start + 1
        while stop < n and stop - start < LANES and group[stop] == group[start]:
            stop += 1
        for lane in range(LANES):  # pad with copies of the last case: the same code path
            columns[lane] = order[min(start + lane, stop - 1)]
        _take(blocks, columns, block)
        simulate_lanes(block, work, out, codes, no_trajectory)
        for lane in range(stop - start):
            for j in range(out.shape[1]):
                metrics[order[start + lane], j] = out[lane, j]
            status[order[start + lane]] = codes[lane]
        start = stop
