"""The case loop: sampled computed-torque feedforward plus impulse feedback (Fig. 1).

Cases run in lockstep blocks of up to LANES, so the RK4 loop, the hot part, and the control
at each sampling instant are vectorized across cases (`dynamics.accelerations_lanes`,
`plants` for the drive's variants, `laws`). Every parameter is per lane (`layout.Blocks`,
arrays shaped (field, lane)), arms and drives included, so any cases can share a block; only
what changes the shape of the loop (N samples, n_sub substeps, the plant variant and so its
state size) keys one. `simulate_many` groups the cases by those, splits each group into
blocks of equal width (`block_width`) and pads the last with copies of its last case;
`simulate` runs one case in a block of copies of itself. A lane's operations do not depend
on the block's width or its other lanes (plain IEEE operations, no reductions across lanes),
so every case's results are bit-identical for any chunking, order or job count.

The caller allocates the plant state, the controller's memory and the scratch
(`Workspace`, from `workspace(n)`); the kernels only fill them.
"""

from collections import namedtuple

import numpy as np

from .dynamics import (
    C12,
    C13,
    C23,
    D11,
    D22,
    D33,
    N_COEFFICIENTS,
    N_CONSTANTS,
    absolute_inertia,
    arm_constants_lanes,
    geared_impulse_response,
    inverse_dynamics,
    link_trig,
    rigid_coefficients,
    solve_symmetric,
)
from .jit import jit, jit_inline
from .kinematics import desired_state, tip_pose
from .laws import (
    computed_torque_lanes,
    drive_feedforward_lanes,
    feedback_lanes,
    feedforward_lanes,
    known_payload,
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
    N_METRICS,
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
from .trig import sincos

# The most cases advanced in lockstep, and the multiple a block's width is rounded up to.
# Per case, 64 lanes run 1.3x faster than 16 (each lane loop's set-up and run-time overlap
# checks are shared by more cases) and as fast as 256 (docs/performance.md); blocks of 8
# still fill two AVX2 registers per row.
LANES = 64
LANE_MULTIPLE = 8
NO_TRAJECTORY = np.empty((0, N_TRAJECTORY_COLUMNS))  # a sweep's blocks record none


def block_width(cases: int) -> int:
    """Lanes per block for a group of `cases` cases: as few blocks of at most LANES as hold
    them, of equal width, rounded up to LANE_MULTIPLE (80 cases: 2 blocks of 40)."""
    blocks = -(-cases // LANES)
    width = -(-cases // blocks)
    return -(-width // LANE_MULTIPLE) * LANE_MULTIPLE

# What a block of n lanes works in: the plant state S (q1..3, qd1..3, and the variant's
# further rows, up to MAX_STATE), the controller's memory, the desired states (field, lane)
# and one lane's (`one`), the metrics' running sums (metric, lane), the tip errors, the
# controller's feedforward, feedback, rate jumps and effort (joint, lane), and scratch (arm
# and drive constants, RK4 inputs, stages and derivatives).
Workspace = namedtuple(
    "Workspace",
    "state control desired one sums error ff feedback jump effort "
    "model_k plant_k plant_p damping inputs stage derivs drive_k",
)
# What the drive's variants work in besides: the coefficients of their lane loops and the
# loops' scratch rows (the springs' and motors' torques, the currents, the links' inputs).
# A kernel given None instead compiles without the drive's code (the paper's plant only):
# numba prunes `drive is None` branches before typing, so a rigid sweep's cold start does
# not compile the drive's variants.
DriveWork = namedtuple("DriveWork", "coefficients spring current motor link")


def workspace(n: int) -> Workspace:
    """A Workspace for blocks of n lanes (of any plant variant)."""
    return Workspace(
        np.empty((MAX_STATE, n)),
        np.empty((CONTROL_STATE, n)),
        np.empty((N_DESIRED, n)),
        np.empty(N_DESIRED),
        np.empty((N_METRICS, n)),
        np.empty((3, n)),
        np.empty((3, n)),
        np.empty((3, n)),
        np.empty((3, n)),
        np.empty((3, n)),
        np.empty((n, N_CONSTANTS)),
        np.empty((n, N_CONSTANTS)),
        np.empty((N_COEFFICIENTS, n)),
        np.empty((3, n)),
        np.empty((8, n)),
        np.empty((MAX_STATE, n)),
        np.empty((4, MAX_STATE, n)),
        np.empty((n, N_DRIVE_CONSTANTS)),
    )


def drive_work(n: int) -> DriveWork:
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

    Every step of a sampling instant is a loop over the lanes (field-major arrays), like the
    RK4 step's, so LLVM vectorizes it across cases; what every lane shares (the desired motion,
    the feedforward of a shared model, the desired momentum in a shared plant) is computed
    once per block: the same inputs give the same bits.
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
    S, C, E, D, sums = w.state, w.damping, w.inputs, w.desired, w.sums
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
    shared_ff = same_path and _same_model(w.model_k, b.loads)
    shared_momentum = same_path and _same_rows(w.plant_k)
    computed_torque = _any_law(b.law, LAW_COMPUTED_TORQUE)
    jumps = _any_jump(b.law)
    # An instant impulse jumps the links' rates, or with flexible joints the rotors' (eq. 20).
    jumped = THETA_DOT if variant >= PLANT_FLEXIBLE else 3
    _desired_lanes(b.task, b.model, 0, ts, same_path, w.one, D)
    for j in range(RIGID_STATE):
        for i in range(n):
            S[j, i] = D[DESIRED_Q + j, i]
    if drive is not None:
        for i in range(n):
            _start_drive(variant, w.plant_k[i], w.drive_k[i], b.loads, i, S)
    for j in range(w.control.shape[0]):  # held command and PID error sums start at 0
        for i in range(n):
            w.control[j, i] = 0.0
    sums[:] = 0.0
    status[:] = STATUS_OK

    for step in range(n_samples + 1):
        if step > 0:
            _desired_lanes(b.task, b.model, step, ts, same_path, w.one, D)
        _track_lanes(b.plant, D, S, w.error, sums)
        if record:
            _record_state(trajectory[step], step * ts[0], b.plant, D, S)
            _record_drive_state(trajectory[step], variant, w.drive_k[0], S)
        if step == n_samples:
            break
        feedforward_lanes(w.model_k, b.loads, D, shared_ff, w.ff)
        if drive is not None:  # the drive's rotors and friction
            drive_feedforward_lanes(w.drive_k, D, w.ff)
        feedback_lanes(b.law, D, S, w.control, ts, w.feedback)
        if computed_torque:
            computed_torque_lanes(w.model_k, w.drive_k, b.law, b.loads, D, S, w.feedback)
        if jumps:  # (nested: numba prunes a plain `drive is None` only)
            if drive is None:
                _rate_jumps(w.plant_p, w.feedback, S, w.jump)
            elif variant == PLANT_RIGID:
                _rate_jumps(w.plant_p, w.feedback, S, w.jump)
            else:
                _drive_jumps(variant, w.plant_k, w.drive_k, w.feedback, S, w.jump)
        _act_lanes(b.law, w.ff, w.feedback, w.jump, jumped, ts, S, w.control, w.effort)
        if drive is not None:
            if dc:
                for i in range(n):
                    _command_voltage(w.drive_k[i], S, w.control, i, variant)
        _add_effort_lanes(w.ff, w.effort, ts, sums)
        _add_momentum_lanes(w.plant_k, D, shared_momentum, sums)
        if record:
            row = trajectory[step]
            for j in range(3):
                row[TR_TAU_FF + j], row[TR_IMPULSE + j] = w.ff[j, 0], w.effort[j, 0]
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
                    _track_currents(variant, w.drive_k, S, E, sums)
                rk4_drive_lanes(
                    variant, w.plant_p, drive.coefficients, S, E, C, h, w.stage, w.derivs,
                    drive.spring, drive.current, drive.motor, drive.link,
                )  # fmt: skip
                if dc:
                    _track_currents(variant, w.drive_k, S, E, sums)
        for i in range(n):
            if alive[i] and not _bounded(S, i, m, variant >= PLANT_FLEXIBLE):
                alive[i] = False
                status[i] = STATUS_DIVERGED
                if record and i == 0:
                    trajectory[step + 1 :] = np.nan
        if not alive.any():
            break

    for i in range(n):
        for f in range(metrics.shape[1]):
            metrics[i, f] = sums[f, i]
        if dc:
            metrics[i, ELECTRICAL_ENERGY] = S[current_row(variant) + 3, i]
        else:
            for j in range(4):  # peak currents and electrical energy: none without a motor
                metrics[i, PEAK_CURRENT + j] = np.nan
        _finish(metrics[i], n_samples, alive[i])


@jit_inline
def _desired_lanes(task, model, step, ts, same_path, one, D):
    """D (N_DESIRED, n): each lane's desired state at t_k = step Ts; lane 0's where they share
    the path (`_same_path`). Scalar: the inverse kinematics calls libm."""
    for i in range(D.shape[1]):
        if i == 0 or not same_path:
            desired_state(task, model, i, step * ts[i], one)
        for j in range(N_DESIRED):
            D[j, i] = one[j]


@jit
def _same_rows(K):
    """Do all lanes (rows of K) hold the same constants?"""
    for i in range(1, K.shape[0]):
        for c in range(K.shape[1]):
            if K[i, c] != K[0, c]:
                return False
    return True


@jit
def _same_model(K, loads):
    """Do all lanes share the controller's model K and the payload it compensates?"""
    for i in range(1, K.shape[0]):
        if known_payload(loads, i) != known_payload(loads, 0):
            return False
    return _same_rows(K)


@jit
def _any_law(law, which):
    for i in range(law.shape[1]):
        if law[LAW, i] == which:
            return True
    return False


@jit
def _any_jump(law):
    """Does any lane apply its impulse as an instant rate jump?"""
    for i in range(law.shape[1]):
        if law[LAW, i] == LAW_IMPULSE and law[IMPULSE_MODE, i] != IMPULSE_HOLD:
            return True
    return False


@jit_inline
def _track_lanes(plant, D, S, error, sums):
    """Tip error of every lane against its desired pose: the peak, final and RMS sums.

    Two loops, so that each reads and writes few enough rows for LLVM to vectorize it
    (its run-time overlap checks grow with their product); error (3, n): scratch.
    """
    for i in range(S.shape[1]):
        x, y, phi = tip_pose(
            plant[LENGTH, i], plant[LENGTH + 1, i], plant[LENGTH + 2, i],
            S[0, i], S[1, i], S[2, i],
        )  # fmt: skip
        error[0, i] = abs(D[DESIRED_POSE, i] - x)
        error[1, i] = abs(D[DESIRED_POSE + 1, i] - y)
        error[2, i] = abs(D[DESIRED_POSE + 2, i] - phi)
    for j in range(3):
        for i in range(S.shape[1]):
            err = error[j, i]
            sums[PEAK_ERR + j, i] = max(sums[PEAK_ERR + j, i], err)
            sums[RMS_ERR + j, i] += err * err
            sums[FINAL_ERR + j, i] = err


@jit_inline
def _rate_jumps(P, J, S, jump):
    """jump (3, n): the rigid joints' rate jumps M_plant(q)^-1 J of impulses J (eq. 20).

    P: the lanes' plant coefficients (`rigid_coefficients`). In absolute coordinates, as
    `accelerations_lanes` (D(a) from P, `solve_symmetric` on L^-T J), written out in the loop
    so that it is vectorized.
    """
    for i in range(S.shape[1]):
        a2 = S[0, i] + S[1, i]
        s1, c1 = sincos(S[0, i])
        s2, c2 = sincos(a2)
        s3, c3 = sincos(a2 + S[2, i])
        d12 = P[C12, i] * (c1 * c2 + s1 * s2)
        d13 = P[C13, i] * (c1 * c3 + s1 * s3)
        d23 = P[C23, i] * (c2 * c3 + s2 * s3)
        a1, a2, a3 = solve_symmetric(
            (P[D11, i], d12, d13, P[D22, i], d23, P[D33, i]),
            J[0, i] - J[1, i], J[1, i] - J[2, i], J[2, i],
        )  # fmt: skip
        jump[0, i], jump[1, i], jump[2, i] = a1, a2 - a1, a3 - a2


@jit_inline
def _drive_jumps(variant, K, DK, J, S, jump):
    """jump (3, n) of impulses J with the drive (docs/model.md, section 10): rigid joints with
    rotors, qd by (M_plant + diag(B))^-1 J; flexible joints, the rotors theta_dot by J / B.
    (A DC motor cannot deliver one; the config layer refuses it.)"""
    for i in range(S.shape[1]):
        dk = DK[i]
        if variant >= PLANT_FLEXIBLE:
            for j in range(3):
                jump[j, i] = J[j, i] / dk[DK_B + j]
        else:
            jump[0, i], jump[1, i], jump[2, i] = geared_impulse_response(
                K[i], dk[DK_B], dk[DK_B + 1], dk[DK_B + 2], S[0, i], S[1, i], S[2, i],
                J[0, i], J[1, i], J[2, i],
            )  # fmt: skip


@jit_inline
def _act_lanes(law, FF, FB, jump, jumped, ts, S, control, effort):
    """Every lane acts on its law's feedback FB; effort (3, n) out, on the scale of impulse.

    The impulse law holds tau_ff + J / Ts, or (instant) jumps the rates by `jump` (state rows
    `jumped` on) and holds tau_ff; its effort is J. PID holds tau_ff + FB, computed torque FB
    itself (its effort (tau - tau_ff) Ts), the feedforward law tau_ff (effort 0). Selects
    only, so that the loop is vectorized.
    """
    for j in range(3):
        for i in range(S.shape[1]):
            kind, ff, fb = law[LAW, i], FF[j, i], FB[j, i]
            impulse = kind == LAW_IMPULSE
            hold = law[IMPULSE_MODE, i] == IMPULSE_HOLD
            rate = S[jumped + j, i]
            S[jumped + j, i] = rate + jump[j, i] if impulse and not hold else rate
            if impulse:
                command = ff + fb / ts[i] if hold else ff
            elif kind == LAW_PID:
                command = ff + fb
            elif kind == LAW_COMPUTED_TORQUE:
                command = fb
            else:  # LAW_FEEDFORWARD
                command = ff
            control[HELD_TORQUE + j, i] = command
            if impulse:
                effort[j, i] = fb
            elif kind == LAW_PID:
                effort[j, i] = fb * ts[i]
            elif kind == LAW_COMPUTED_TORQUE:
                effort[j, i] = (fb - ff) * ts[i]
            else:
                effort[j, i] = 0.0


@jit_inline
def _add_effort_lanes(FF, effort, ts, sums):
    """Sum the correction impulse |J_k| and the feedforward impulse |tau_ff| Ts per joint."""
    for j in range(3):
        for i in range(FF.shape[1]):
            sums[CORRECTION_IMPULSE + j, i] += abs(effort[j, i])
            sums[FEEDFORWARD_IMPULSE + j, i] += abs(FF[j, i]) * ts[i]


@jit_inline
def _add_momentum_lanes(K, D, shared, sums):
    """Sum |M_plant(q_d) qd_d| over the joints at a sampling instant (`desired_momentum`);
    once where every lane has the same plant and desired state."""
    n = D.shape[1]
    value = 0.0
    for i in range(n):
        if i == 0 or not shared:
            value = _momentum(K[i], D, i)
        sums[DESIRED_MOMENTUM, i] += value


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
def _record_state(row, t, plant, D, S):
    """Lane 0's sample into a trajectory row; the control columns NaN until it acts."""
    row[TR_T] = t
    row[TR_POSE], row[TR_POSE + 1], row[TR_POSE + 2] = tip_pose(
        plant[LENGTH, 0], plant[LENGTH + 1, 0], plant[LENGTH + 2, 0], S[0, 0], S[1, 0], S[2, 0]
    )
    for j in range(3):
        row[TR_POSE_DES + j] = D[DESIRED_POSE + j, 0]
        row[TR_Q + j] = S[j, 0]
        row[TR_Q_DES + j] = D[DESIRED_Q + j, 0]
        row[TR_QD + j] = S[3 + j, 0]
        row[TR_QD_DES + j] = D[DESIRED_QD + j, 0]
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
def _track_currents(variant, drive_k, S, E, sums):
    """The peak |i| of every lane, under the voltages E held over the substep."""
    for i in range(S.shape[1]):
        for j in range(3):
            current = abs(_current(variant, drive_k[i], S, i, j, E[j, i]))
            sums[PEAK_CURRENT + j, i] = max(sums[PEAK_CURRENT + j, i], current)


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
def _momentum(k, D, i):
    """|M_plant(q_d) qd_d| summed over the joints, of lane i (plant constants k).

    The generalized momentum of the desired motion in the plant: M qd = L^T D(a) ad with the
    absolute rates ad = L qd (core.dynamics).
    """
    q, qd = DESIRED_Q, DESIRED_QD
    c1, s1, c2, s2, c3, s3 = link_trig(D[q, i], D[q + 1, i], D[q + 2, i])
    (d11, d12, d13, d22, d23, d33), _ = absolute_inertia(k, c1, s1, c2, s2, c3, s3)
    ad1 = D[qd, i]
    ad2 = ad1 + D[qd + 1, i]
    ad3 = ad2 + D[qd + 2, i]
    p1 = d11 * ad1 + d12 * ad2 + d13 * ad3
    p2 = d12 * ad1 + d22 * ad2 + d23 * ad3
    p3 = d13 * ad1 + d23 * ad2 + d33 * ad3
    return abs(p1 + p2 + p3) + abs(p2 + p3) + abs(p3)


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


def _take(blocks, columns, into=None):
    """The lanes `columns` of blocks, as Blocks of contiguous (field, len(columns)) arrays
    (into: Blocks of that shape to fill instead of new ones)."""
    if into is None:
        return Blocks(*(np.ascontiguousarray(b[:, columns]) for b in blocks))
    for b, out in zip(blocks, into, strict=True):
        np.take(b, columns, axis=1, out=out)
    return into


def simulate(blocks, metrics, trajectory):
    """Run case 0 of `blocks`; fill metrics (N_METRICS,) and, if it has rows, trajectory.

    The case runs as lane 0 of a block of copies of itself, as every case runs in
    `simulate_many`, so the results are the same bits. Returns STATUS_OK or STATUS_DIVERGED.
    """
    width = block_width(1)
    block = _take(blocks, np.zeros(width, dtype=np.int64))
    rigid = variant_of(block.drive, 0) == PLANT_RIGID
    out = np.empty((width, metrics.shape[0]))
    status = np.empty(width, dtype=np.int64)
    drive = None if rigid else drive_work(width)
    simulate_lanes(block, workspace(width), out, status, trajectory, drive)
    metrics[:] = out[0]
    return int(status[0])


def simulate_many(blocks, metrics, status):
    """Run every case (lane) of `blocks`; fill metrics (n, N_METRICS) and status (n,).

    Cases sharing N_SAMPLES, N_SUB and the plant variant (a group) run in blocks of
    `block_width` lanes, the last padded with copies of its last case. The loop over the
    blocks is Python: a block of 64 lanes runs for milliseconds, and numba would link and
    LLVM re-optimize all of `simulate_lanes` into a jitted loop, seconds of compile time.
    """
    plant = np.empty(blocks.drive.shape[1])
    variants(blocks.drive, plant)
    keys = np.vstack([blocks.sim[[N_SAMPLES, N_SUB]], plant[None, :]])
    order = np.lexsort(keys[::-1])  # stable
    ordered = keys[:, order]
    starts = np.flatnonzero(np.any(ordered[:, 1:] != ordered[:, :-1], axis=0)) + 1
    for cases in np.split(order, starts):
        if len(cases):
            _run_group(blocks, cases, metrics, status, plant[cases[0]] == PLANT_RIGID)


def _run_group(blocks, cases, metrics, status, rigid):
    """Run one group's cases in blocks of `block_width(len(cases))` lanes."""
    width = block_width(len(cases))
    block = _take(blocks, np.full(width, cases[0]))  # refilled block by block below
    work = workspace(width)
    drive = None if rigid else drive_work(width)  # None: the kernel without the drive's code
    out = np.empty((width, metrics.shape[1]))
    codes = np.empty(width, dtype=np.int64)
    for start in range(0, len(cases), width):
        lanes = cases[start : start + width]
        columns = np.concatenate([lanes, np.full(width - len(lanes), lanes[-1])])
        simulate_lanes(_take(blocks, columns, block), work, out, codes, NO_TRAJECTORY, drive)
        metrics[lanes] = out[: len(lanes)]
        status[lanes] = codes[: len(lanes)]

