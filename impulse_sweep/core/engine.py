"""The case loop: sampled computed-torque feedforward plus impulse feedback (Fig. 1).

Cases run LANES at a time in lockstep, so the RK4 loop, the hot part, is vectorized across
cases (`dynamics.accelerations_lanes`, and `plants` for the drive's variants). Every
parameter is per lane (`layout.Blocks`, arrays shaped (field, lane)), arms and drives
included, so any cases can share a block; only what changes the shape of the loop (N
samples, n_sub substeps, the plant variant and so its state size) keys one. `simulate_many`
groups the cases by those and pads a group's last block with copies of its last case;
`simulate` runs one case in a block of copies of itself. Every case therefore takes the same
code path whatever block it lands in, and its results are bit-identical for any chunking,
order or job count.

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
    geared_impulse_response,
    impulse_response,
    inverse_dynamics,
    link_trig,
    rigid_coefficients,
)
from .jit import jit, jit_inline
from .kinematics import desired_state, tip_pose
from .laws import (
    computed_torque_law,
    drive_feedforward,
    feedforward,
    impulse_law,
    pid_law,
    voltage_command,
)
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
    ELECTRICAL_ENERGY,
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
    MAX_STATE,
    N_DESIRED,
    N_SAMPLES,
    N_SUB,
    N_TRAJECTORY_COLUMNS,
    PAYLOAD_FORCE,
    PEAK_CURRENT,
    PEAK_ERR,
    PLANT_FLEXIBLE,
    PLANT_FLEXIBLE_DC,
    PLANT_GEARED,
    PLANT_GEARED_DC,
    PLANT_RIGID,
    RIGID_STATE,
    RMS_ERR,
    SAMPLING_TIME,
    STATUS_DIVERGED,
    STATUS_OK,
    THETA,
    THETA_DOT,
    TOTAL_IMPULSE,
    TR_CURRENT,
    TR_IMPULSE,
    TR_POSE,
    TR_POSE_DES,
    TR_Q,
    TR_Q_DES,
    TR_QD,
    TR_QD_DES,
    TR_T,
    TR_TAU_FF,
    TR_THETA,
    TR_VOLTAGE,
    Blocks,
)
from .plants import (
    DK_B,
    DK_DC,
    DK_FRICTION,
    DK_K,
    DK_KE,
    DK_KT,
    DK_L,
    DK_R,
    N_DRIVE_COEFFICIENTS,
    N_DRIVE_CONSTANTS,
    add_rotor_inertia,
    current_row,
    drive_coefficients,
    drive_constants,
    rate_row,
    rk4_drive_lanes,
    rk4_lanes,
    state_size,
    variant_of,
    variants,
)

# Cases advanced in lockstep. 16 doubles fill four AVX2 or two AVX-512 registers twice over;
# fewer lanes leave LLVM's vectorized loop too short to pay for itself (docs/performance.md).
LANES = 16

# What a block of n lanes works in: the plant state S (q1..3, qd1..3, and the variant's
# further rows, up to MAX_STATE), the controller's memory, and scratch (desired states, arm
# and drive constants, RK4 inputs, stages and derivatives).
Workspace = namedtuple(
    "Workspace",
    "state control desired model_k plant_k plant_p damping inputs stage derivs drive_k",
)
# What the drive's variants work in besides: the coefficients of their lane loops and the
# loops' scratch rows (the springs' and motors' torques, the currents, the links' inputs).
# A kernel given None instead compiles without the drive's code (the paper's plant only):
# numba prunes `drive is None` branches before typing, so a rigid sweep's cold start does
# not compile the drive's variants.
DriveWork = namedtuple("DriveWork", "coefficients spring current motor link")


@jit
def workspace(n):
    """A Workspace for blocks of n lanes (of any plant variant)."""
    return Workspace(
        np.empty((MAX_STATE, n)),
        np.empty((CONTROL_STATE, n)),
        np.empty((n, N_DESIRED)),
        np.empty((n, N_CONSTANTS)),
        np.empty((n, N_CONSTANTS)),
        np.empty((N_COEFFICIENTS, n)),
        np.empty((3, n)),
        np.empty((8, n)),
        np.empty((MAX_STATE, n)),
        np.empty((4, MAX_STATE, n)),
        np.empty((n, N_DRIVE_CONSTANTS)),
    )


@jit
def drive_work(n):
    """A DriveWork for blocks of n lanes of the drive's variants."""
    return DriveWork(
        np.empty((N_DRIVE_COEFFICIENTS, n)),
        np.empty((3, n)),
        np.empty((3, n)),
        np.empty((3, n)),
        np.empty((5, n)),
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
def simulate_lanes(b, w, metrics, status, trajectory, drive):
    """Run a block of cases in lockstep; they must share N_SAMPLES, N_SUB and plant variant.

    b: Blocks of (field, n) arrays; w: a Workspace of n lanes; drive: None for a block of the
    rigid variant (the paper's plant), else a DriveWork of n lanes; metrics (n, N_METRICS) and
    status (n,) out; if trajectory (N+1, N_TRAJECTORY_COLUMNS) has rows, lane 0's samples are
    recorded into it. A lane whose state is not finite, or whose joint or rotor rate exceeds
    DIVERGENCE_RATE, after a sampling interval is STATUS_DIVERGED and its metrics NaN. Lanes
    never mix: each is computed with the same operations as it would be alone.
    """
    n = b.sim.shape[1]
    n_samples = int(b.sim[N_SAMPLES, 0])
    n_sub = int(b.sim[N_SUB, 0])
    variant = variant_of(b.drive, 0)
    m = state_size(variant)
    dc = variant == PLANT_GEARED_DC or variant == PLANT_FLEXIBLE_DC
    record = trajectory.shape[0] > 0
    arm_constants_lanes(b.model, w.model_k)
    arm_constants_lanes(b.plant, w.plant_k)
    rigid_coefficients(w.plant_k, w.plant_p)
    drive_constants(b.drive, w.drive_k)
    geared = variant == PLANT_GEARED or variant == PLANT_GEARED_DC
    if drive is not None:
        drive_coefficients(w.drive_k, drive.coefficients)
        if geared:
            add_rotor_inertia(drive.coefficients, w.plant_p)
    ts = b.sim[SAMPLING_TIME].copy()
    h = ts / n_sub
    S, C, E = w.state, w.damping, w.inputs
    for j in range(3):
        for i in range(n):
            C[j, i] = b.loads[DAMPING + j, i]
            if geared:  # rigid joints: the rotor's friction b acts on qd
                C[j, i] += w.drive_k[i, DK_FRICTION + j]
    for j in range(E.shape[0]):
        for i in range(n):
            E[j, i] = 0.0
    alive = np.ones(n, dtype=np.bool_)
    same_path = _same_path(b)
    for i in range(n):
        desired_state(b.task, b.model, i, 0.0, w.desired[i])
        for j in range(RIGID_STATE):
            S[j, i] = w.desired[i, DESIRED_Q + j]
        if drive is not None:
            _start_drive(variant, w.plant_k[i], w.drive_k[i], b.loads, i, S)
    for j in range(w.control.shape[0]):  # held command and PID error sums start at 0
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
            _record_drive_state(trajectory[step], variant, w.drive_k[0], S)
        if step == n_samples:
            break
        d = w.desired[0]
        trig = link_trig(d[DESIRED_Q], d[DESIRED_Q + 1], d[DESIRED_Q + 2])
        for i in range(n):
            d = w.desired[i]
            if i > 0 and not same_path:  # the same desired angles give the same bits
                trig = link_trig(d[DESIRED_Q], d[DESIRED_Q + 1], d[DESIRED_Q + 2])
            ff1, ff2, ff3 = feedforward(w.model_k[i], b.loads, i, d)
            if drive is not None:  # the drive's rotors and friction
                ff1, ff2, ff3 = drive_feedforward(w.drive_k[i], d, ff1, ff2, ff3)
            if b.law[LAW, i] == LAW_IMPULSE:
                j1, j2, j3 = impulse_law(b.law, i, d, S)
                if drive is None:
                    _apply(b.law, i, w.plant_k[i], ff1, ff2, ff3, j1, j2, j3, ts[i], S, w.control)
                else:
                    _apply_drive(b.law, i, variant, w.plant_k[i], w.drive_k[i], ff1, ff2, ff3,
                                 j1, j2, j3, ts[i], S, w.control)  # fmt: skip
            else:
                j1, j2, j3 = _torque_law(b.law, b.loads, w.model_k[i], w.drive_k[i], i, d,
                                         ff1, ff2, ff3, ts[i], S, w.control)  # fmt: skip
            if drive is not None:
                if dc:
                    _command_voltage(w.drive_k[i], S, w.control, i, variant)
            _add_effort(metrics[i], ff1, ff2, ff3, j1, j2, j3, ts[i])
            _add_momentum(metrics[i], w.plant_k[i], d, trig)
            if record and i == 0:
                row = trajectory[step]
                row[TR_TAU_FF], row[TR_TAU_FF + 1], row[TR_TAU_FF + 2] = ff1, ff2, ff3
                row[TR_IMPULSE], row[TR_IMPULSE + 1], row[TR_IMPULSE + 2] = j1, j2, j3
                if drive is not None:
                    if dc:
                        _record_voltage(row, variant, w.drive_k[0], S, w.control)
        for sub in range(n_sub):
            if drive is None:
                _plant_inputs(b.loads, step * n_sub + sub, w.control, E)
                rk4_lanes(w.plant_p, S, E, C, h, w.stage, w.derivs)
            elif variant == PLANT_RIGID:  # (a drive block may hold the rigid variant too)
                _plant_inputs(b.loads, step * n_sub + sub, w.control, E)
                rk4_lanes(w.plant_p, S, E, C, h, w.stage, w.derivs)
            else:
                if variant == PLANT_GEARED:
                    _plant_inputs(b.loads, step * n_sub + sub, w.control, E)
                else:
                    _drive_inputs(b.loads, step * n_sub + sub, w.control, E)
                if dc:
                    _track_currents(variant, w.drive_k, S, E, metrics)
                rk4_drive_lanes(
                    variant, w.plant_p, drive.coefficients, S, E, C, h, w.stage, w.derivs,
                    drive.spring, drive.current, drive.motor, drive.link,
                )  # fmt: skip
                if dc:
                    _track_currents(variant, w.drive_k, S, E, metrics)
        for i in range(n):
            if alive[i] and not _bounded(S, i, m, variant >= PLANT_FLEXIBLE):
                alive[i] = False
                status[i] = STATUS_DIVERGED
                if record and i == 0:
                    trajectory[step + 1 :] = np.nan
        if not alive.any():
            break

    for i in range(n):
        if dc:
            metrics[i, ELECTRICAL_ENERGY] = S[current_row(variant) + 3, i]
        else:
            for j in range(4):  # peak currents and electrical energy: none without a motor
                metrics[i, PEAK_CURRENT + j] = np.nan
        _finish(metrics[i], n_samples, alive[i])


@jit_inline
def _start_drive(variant, k, dk, loads, i, S):
    """The start of lane i beyond q, qd (docs/model.md, section 10).

    At rest the joints hold the true arm and load, s = g_plant(q) - J(q)^T F_payload: flexible
    joints start wound up, theta = q + s / k, theta_dot = qd; DC motors start with the current
    s / (n k_t) where L > 0 (0 where L = 0: it follows the voltage), the energy at 0.
    """
    s1, s2, s3 = inverse_dynamics(
        k, S[0, i], S[1, i], S[2, i], 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, -loads[PAYLOAD_FORCE, i]
    )
    hold = (s1, s2, s3)
    if variant >= PLANT_FLEXIBLE:
        for j in range(3):
            S[THETA + j, i] = S[j, i] + hold[j] / dk[DK_K + j]
            S[THETA_DOT + j, i] = S[3 + j, i]
    if variant == PLANT_GEARED_DC or variant == PLANT_FLEXIBLE_DC:
        first = current_row(variant)
        for j in range(3):
            S[first + j, i] = hold[j] / dk[DK_KT + j] if dk[DK_L + j] > 0.0 else 0.0
        S[first + 3, i] = 0.0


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
def _record_drive_state(row, variant, dk, S):
    """Lane 0's motor angles (flexible joints) and, where L > 0, currents; else NaN."""
    for j in range(3):
        row[TR_THETA + j] = S[THETA + j, 0] if variant >= PLANT_FLEXIBLE else np.nan
        row[TR_VOLTAGE + j] = np.nan
        row[TR_CURRENT + j] = np.nan
        if dk[DK_DC] == 1.0 and dk[DK_L + j] > 0.0:
            row[TR_CURRENT + j] = S[current_row(variant) + j, 0]


@jit_inline
def _record_voltage(row, variant, dk, S, control):
    """Lane 0's held voltages and the currents once they are applied."""
    for j in range(3):
        row[TR_VOLTAGE + j] = control[HELD_TORQUE + j, 0]
        row[TR_CURRENT + j] = _current(variant, dk, S, 0, j, control[HELD_TORQUE + j, 0])


@jit_inline
def _current(variant, dk, S, i, j, voltage):
    """Motor current j of lane i: the state's where L > 0, else (V - k_b n w) / R."""
    if dk[DK_L + j] > 0.0:
        return S[current_row(variant) + j, i]
    return (voltage - dk[DK_KE + j] * S[rate_row(variant) + j, i]) / dk[DK_R + j]


@jit_inline
def _track_currents(variant, drive_k, S, E, metrics):
    """The peak |i| of every lane, under the voltages E held over the substep."""
    for i in range(S.shape[1]):
        for j in range(3):
            current = abs(_current(variant, drive_k[i], S, i, j, E[j, i]))
            metrics[i, PEAK_CURRENT + j] = max(metrics[i, PEAK_CURRENT + j], current)


@jit_inline
def _command_voltage(dk, S, control, i, variant):
    """A DC motor holds the voltage that gives the torque command at the measured rate."""
    T = HELD_TORQUE
    v1, v2, v3 = voltage_command(
        dk, S, i, rate_row(variant),
        control[T, i], control[T + 1, i], control[T + 2, i],
    )  # fmt: skip
    control[T, i], control[T + 1, i], control[T + 2, i] = v1, v2, v3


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
def _apply_drive(law, i, variant, k, dk, ff1, ff2, ff3, j1, j2, j3, ts, S, control):
    """`_apply` with the drive: hold the torque, or jump the rates by the impulse.

    instant (positions unchanged): rigid joints, qd += (M_plant + diag(B))^-1 J (B = 0: eq.
    20's M_plant^-1 J); flexible joints, the impulse acts on the rotors, theta_dot += J / B.
    (A DC motor cannot deliver one; the config layer refuses it.) k, dk: the lane's plant and
    drive constants. The arrays come one by one, here and in every per-sample step: a
    namedtuple of them passed to an inlined step costs a reference count per member and call
    (30 % of a paper case).
    """
    T = HELD_TORQUE
    if law[IMPULSE_MODE, i] == IMPULSE_HOLD:
        control[T, i], control[T + 1, i] = ff1 + j1 / ts, ff2 + j2 / ts
        control[T + 2, i] = ff3 + j3 / ts
        return
    if variant == PLANT_RIGID:
        dw1, dw2, dw3 = impulse_response(k, S[0, i], S[1, i], S[2, i], j1, j2, j3)
        S[3, i] += dw1
        S[4, i] += dw2
        S[5, i] += dw3
    elif variant >= PLANT_FLEXIBLE:
        S[THETA_DOT, i] += j1 / dk[DK_B]
        S[THETA_DOT + 1, i] += j2 / dk[DK_B + 1]
        S[THETA_DOT + 2, i] += j3 / dk[DK_B + 2]
    else:
        dw1, dw2, dw3 = geared_impulse_response(
            k, dk[DK_B], dk[DK_B + 1], dk[DK_B + 2], S[0, i], S[1, i], S[2, i],
            j1, j2, j3,
        )  # fmt: skip
        S[3, i] += dw1
        S[4, i] += dw2
        S[5, i] += dw3
    control[T, i], control[T + 1, i], control[T + 2, i] = ff1, ff2, ff3


@jit_inline
def _torque_law(law, loads, k, dk, i, d, ff1, ff2, ff3, ts, S, control):
    """Hold lane i's torque law's command; return its feedback effort (tau - tau_ff) Ts.

    k, dk: the lane's model and drive constants; arrays one by one, as for `_apply`.
    """
    T = HELD_TORQUE
    if law[LAW, i] == LAW_PID:
        fb1, fb2, fb3 = pid_law(law, i, d, S, control, ts)
        t1, t2, t3 = ff1 + fb1, ff2 + fb2, ff3 + fb3
    elif law[LAW, i] == LAW_COMPUTED_TORQUE:
        t1, t2, t3 = computed_torque_law(k, dk, law, loads, i, d, S)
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


@jit_inline
def _drive_inputs(loads, global_sub, control, E):
    """The inputs of the drive variants over one substep: the held command (torque, or a DC
    motor's voltage) in rows 0-2 apart from the disturbance's joint torques (rows 5-7), which
    act on the links; the tip force in rows 3-4."""
    for i in range(E.shape[1]):
        on = global_sub >= loads[DISTURBANCE_STEP, i]
        for j in range(3):
            E[j, i] = control[HELD_TORQUE + j, i]
            E[5 + j, i] = loads[DISTURBANCE_TORQUE + j, i] if on else 0.0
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
def _bounded(S, i, m, flexible):
    """Is lane i's state (m rows) finite, its joint (and rotor) rates within the bound?"""
    for j in range(m):
        if not np.isfinite(S[j, i]):
            return False
    for j in range(3):
        if abs(S[3 + j, i]) > DIVERGENCE_RATE:
            return False
        if flexible and abs(S[THETA_DOT + j, i]) > DIVERGENCE_RATE:
            return False
    return True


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
        np.empty((like.drive.shape[0], n)),
    )


def simulate(blocks, metrics, trajectory):
    """Run case 0 of `blocks`; fill metrics (N_METRICS,) and, if it has rows, trajectory.

    The case runs as lane 0 of a block of copies of itself, the code path every case takes in
    `simulate_many`, so the results are the same bits. Returns STATUS_OK or STATUS_DIVERGED.
    """
    rigid = variant_of(blocks.drive, 0) == PLANT_RIGID
    return simulate_block(blocks, metrics, trajectory, None if rigid else drive_work(LANES))


@jit
def simulate_block(blocks, metrics, trajectory, drive):
    """`simulate`'s kernel; drive: None (case 0 is of the rigid variant) or a DriveWork."""
    block = _new_blocks(blocks, LANES)
    _take(blocks, np.zeros(LANES, dtype=np.int64), block)
    out = np.empty((LANES, metrics.shape[0]))
    status = np.empty(LANES, dtype=np.int64)
    simulate_lanes(block, workspace(LANES), out, status, trajectory, drive)
    for j in range(metrics.shape[0]):
        metrics[j] = out[0, j]
    return status[0]


def simulate_many(blocks, metrics, status):
    """Run every case (lane) of `blocks`; fill metrics (n, N_METRICS) and status (n,).

    Cases sharing N_SAMPLES, N_SUB and the plant variant run LANES at a time; a group's last
    block is padded with copies of its last case, so every case takes the same code path.
    """
    plant = np.empty(blocks.drive.shape[1])
    variants(blocks.drive, plant)
    keys = np.vstack([blocks.sim[[N_SAMPLES, N_SUB]], plant[None, :]])
    order = np.lexsort(keys[::-1])  # stable
    ordered = keys[:, order]
    group = np.concatenate([[0], np.cumsum(np.any(ordered[:, 1:] != ordered[:, :-1], axis=0))])
    rigid = plant[order] == PLANT_RIGID  # the rigid blocks' kernel compiles without the drive
    if rigid.any():
        run_blocks(blocks, order[rigid], group[rigid], metrics, status, None)
    if not rigid.all():
        run_blocks(blocks, order[~rigid], group[~rigid], metrics, status, drive_work(LANES))


@jit
def run_blocks(blocks, order, group, metrics, status, drive):
    """simulate_many's loop: group[r] is the group of case order[r], non-decreasing in r.

    drive: None where every case is of the rigid variant, else a DriveWork of LANES lanes.
    """
    n = order.shape[0]  # the cases to run (simulate_many passes each kernel its own)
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
        simulate_lanes(block, work, out, codes, no_trajectory, drive)
        for lane in range(stop - start):
            for j in range(out.shape[1]):
                metrics[order[start + lane], j] = out[lane, j]
            status[order[start + lane]] = codes[lane]
        start = stop
