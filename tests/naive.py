"""Plain NumPy reference of the engine spec (issue 2): slow, loop-based, obviously correct.

Written independently of the jitted engine, in the paper's influence-coefficient form
(eqs. 4, 5, 13, 14) instead of closed-form trigonometric sums:

* every point of interest (link centroid, tip) is p = sum_i c_i u(a_i), with u(a) = (cos a, sin a),
  a_i = q_1 + ... + q_i the absolute link angles, so da_i/dq_n = D[i, n] = 1 if n <= i else 0;
* first-order influence coefficients G = dp/dq (2x3) and second-order H = d2p/dq dq (2x3x3);
* link j's angular influence coefficients are Gw_j = D[j] (planar: constant, no H term);
* M = sum_j m_j G_cj^T G_cj + I_j Gw_j^T Gw_j (eq. 5),
  h_n = sum_j m_j G_cj[:, n] . (qd^T H_cj qd) (eqs. 12-13),
  g = grad of the potential = g0 sum_j m_j G_cj[1, :];
* the tip Jacobian is [G_tip; 1 1 1] and Jdot qd = [qd^T H_tip qd; 0].

Arm arguments: every model function takes ``arm``, any object with attributes ``length``,
``centroid``, ``mass``, ``inertia`` (3-sequences) and ``gravity`` (float), e.g. the ``Arm``
namedtuple below (``YANG3R`` = Table 1, ``arm_from_row(row)`` from a parameter row) or
``impulse_sweep.arm.Arm``. Cases are flat float64 rows in the layout of
``impulse_sweep.core.layout``; ``make_row`` builds one.
"""

from collections import namedtuple

import numpy as np

from impulse_sweep.core import layout as L

Arm = namedtuple("Arm", "length centroid mass inertia gravity")
YANG3R = Arm((0.6, 0.5, 0.15), (0.25, 0.23, 0.1), (4.5, 3.8, 3.2), (1.0, 0.6, 0.1), 9.81)

# D[i, n] = d a_i / d q_n: link i turns with joints 1..i.
D = np.tril(np.ones((3, 3)))


def arm_from_row(row):
    """The ``Arm`` stored in a parameter row."""
    return Arm(
        row[L.LENGTH : L.LENGTH + 3],
        row[L.CENTROID : L.CENTROID + 3],
        row[L.MASS : L.MASS + 3],
        row[L.INERTIA : L.INERTIA + 3],
        float(row[L.GRAVITY]),
    )


# ---------------------------------------------------------------- influence coefficients


def point_influence(q, c):
    """Point p = sum_i c_i u(a_i): returns p (2,), G = dp/dq (2, 3), H = d2p/dq2 (2, 3, 3)."""
    a = np.cumsum(q)
    u = np.array([np.cos(a), np.sin(a)])  # u[:, i] = u(a_i)
    du = np.array([-np.sin(a), np.cos(a)])  # du/da
    p = u @ c
    G = np.einsum("ki,i,in->kn", du, c, D)
    H = np.einsum("ki,i,in,im->knm", -u, c, D, D)  # d2u/da2 = -u
    return p, G, H


def centroid_weights(arm, j):
    """Weights c with p_cj = sum_i c_i u(a_i): full lengths of links before j, then r_j."""
    c = np.zeros(3)
    c[:j] = np.asarray(arm.length, float)[:j]
    c[j] = arm.centroid[j]
    return c


# ---------------------------------------------------------------- dynamics


def mass_matrix(q, arm=YANG3R):
    """Inertia matrix M(q) (3x3), eq. 5."""
    M = np.zeros((3, 3))
    for j in range(3):
        _, G, _ = point_influence(q, centroid_weights(arm, j))
        M += arm.mass[j] * G.T @ G + arm.inertia[j] * np.outer(D[j], D[j])
    return M


def bias_torques(q, qd, arm=YANG3R):
    """Coriolis and centrifugal torques h(q, qd) (no gravity), eqs. 12-13."""
    qd = np.asarray(qd, float)
    h = np.zeros(3)
    for j in range(3):
        _, G, H = point_influence(q, centroid_weights(arm, j))
        acc = np.einsum("knm,n,m->k", H, qd, qd)  # centroid acceleration at qdd = 0
        h += arm.mass[j] * G.T @ acc
    return h


def gravity_torques(q, arm=YANG3R):
    """Gravity torques g(q) = dV/dq, gravity along -y."""
    g = np.zeros(3)
    for j in range(3):
        _, G, _ = point_influence(q, centroid_weights(arm, j))
        g += arm.gravity * arm.mass[j] * G[1]
    return g


def forward_dynamics(q, qd, tau, arm=YANG3R):
    """Joint accelerations under joint torques tau, no damping or payload (eq. 19)."""
    rhs = np.asarray(tau, float) - bias_torques(q, qd, arm) - gravity_torques(q, arm)
    return np.linalg.solve(mass_matrix(q, arm), rhs)


def kinetic_energy(q, qd, arm=YANG3R):
    """Kinetic energy, eq. 2, summed link by link from centroid and angular velocities."""
    qd = np.asarray(qd, float)
    T = 0.0
    for j in range(3):
        _, G, _ = point_influence(q, centroid_weights(arm, j))
        v = G @ qd
        w = D[j] @ qd
        T += 0.5 * (arm.mass[j] * v @ v + arm.inertia[j] * w * w)
    return T


def potential_energy(q, arm=YANG3R):
    """Gravitational potential energy sum_j m_j g y_cj (zero at the base height)."""
    V = 0.0
    for j in range(3):
        p, _, _ = point_influence(q, centroid_weights(arm, j))
        V += arm.mass[j] * arm.gravity * p[1]
    return V


# ---------------------------------------------------------------- kinematics


def forward_kinematics(q, arm=YANG3R):
    """Tip pose (x, y, phi), phi = q1 + q2 + q3 (not wrapped)."""
    p, _, _ = point_influence(q, np.asarray(arm.length, float))
    return np.array([p[0], p[1], np.sum(q)])


def jacobian(q, arm=YANG3R):
    """Tip Jacobian (3x3), rows x, y, phi."""
    _, G, _ = point_influence(q, np.asarray(arm.length, float))
    return np.vstack([G, np.ones(3)])


def jacobian_dot_qd(q, qd, arm=YANG3R):
    """Jdot(q, qd) qd = [qd^T H_tip qd, 0]."""
    _, _, H = point_influence(q, np.asarray(arm.length, float))
    return np.append(np.einsum("knm,n,m->k", H, qd, qd), 0.0)


def inverse_kinematics(x, y, phi, arm=YANG3R, elbow_sign=1.0):
    """Joint angles for tip pose (x, y, phi); elbow_sign +1 -> up (q2 < 0), -1 -> down (q2 > 0).

    q1 = atan2(wy, wx) - atan2(l2 s2, l1 + l2 c2), q3 = phi - q1 - q2, nothing wrapped.
    Raises ValueError when the wrist is out of reach or the elbow is singular (|sin q2| < 1e-6).
    """
    l1, l2, l3 = arm.length
    wx, wy = x - l3 * np.cos(phi), y - l3 * np.sin(phi)
    c2 = (wx * wx + wy * wy - l1 * l1 - l2 * l2) / (2.0 * l1 * l2)
    if not abs(c2) <= 1.0:
        raise ValueError(f"pose ({x}, {y}, {phi}) is out of reach")
    s2 = -np.sign(elbow_sign) * np.sqrt(1.0 - c2 * c2)
    if abs(s2) < 1e-6:
        raise ValueError(f"pose ({x}, {y}, {phi}) is singular (|sin q2| < 1e-6)")
    q2 = np.arctan2(s2, c2)
    q1 = np.arctan2(wy, wx) - np.arctan2(l2 * s2, l1 + l2 * c2)
    return np.array([q1, q2, phi - q1 - q2])


# ---------------------------------------------------------------- desired motion


def time_scaling(tau, profile):
    """(s, ds/dtau, d2s/dtau2) of the quintic (PROFILE 0) or cubic (PROFILE 1) profile."""
    if profile == L.PROFILE_QUINTIC:
        return (
            10 * tau**3 - 15 * tau**4 + 6 * tau**5,
            30 * tau**2 - 60 * tau**3 + 30 * tau**4,
            60 * tau - 180 * tau**2 + 120 * tau**3,
        )
    if profile == L.PROFILE_CUBIC:
        return 3 * tau**2 - 2 * tau**3, 6 * tau - 6 * tau**2, 6 - 12 * tau
    raise ValueError(f"unknown profile {profile}")


def desired_state(row, t):
    """Desired (pose (3,), q_d, qd_d, qdd_d) at time t; for t >= T the end pose, at rest."""
    arm = arm_from_row(row)
    start, end = row[L.START : L.START + 3], row[L.END : L.END + 3]
    T = row[L.DURATION]
    if t >= T:
        s, ds, dds = 1.0, 0.0, 0.0
    else:
        s, ds, dds = time_scaling(t / T, row[L.PROFILE])
    pose = start + s * (end - start)
    V = ds / T * (end - start)
    A = dds / T**2 * (end - start)
    try:
        q = inverse_kinematics(*pose, arm, row[L.ELBOW])
    except ValueError as err:
        raise ValueError(f"desired path fails at t = {t}: {err}") from None
    J = jacobian(q, arm)
    qd = np.linalg.solve(J, V)
    qdd = np.linalg.solve(J, A - jacobian_dot_qd(q, qd, arm))
    return pose, q, qd, qdd


# ---------------------------------------------------------------- simulation


def plant_acceleration(row, q, qd, tau, disturbed):
    """qdd from M qdd + h + g = tau + J^T [Fx, Fy, 0] - C qd + tau_d (eqs. 15-19)."""
    arm = arm_from_row(row)
    force = np.array([0.0, -row[L.PAYLOAD_FORCE], 0.0])
    tau_d = np.zeros(3)
    if disturbed:
        force[:2] += row[L.DISTURBANCE_FORCE : L.DISTURBANCE_FORCE + 2]
        tau_d = row[L.DISTURBANCE_TORQUE : L.DISTURBANCE_TORQUE + 3]
    C = row[L.DAMPING : L.DAMPING + 3]
    rhs = (
        tau + jacobian(q, arm).T @ force - C * qd + tau_d
        - bias_torques(q, qd, arm) - gravity_torques(q, arm)
    )  # fmt: skip
    return np.linalg.solve(mass_matrix(q, arm), rhs)


def rk4_step(row, q, qd, h, tau, disturbed):
    """One classic RK4 step of (q, qd)' = (qd, qdd) under constant tau and disturbance state."""

    def f(q_, qd_):
        return plant_acceleration(row, q_, qd_, tau, disturbed)

    k1q, k1v = qd, f(q, qd)
    k2q, k2v = qd + h / 2 * k1v, f(q + h / 2 * k1q, qd + h / 2 * k1v)
    k3q, k3v = qd + h / 2 * k2v, f(q + h / 2 * k2q, qd + h / 2 * k2v)
    k4q, k4v = qd + h * k3v, f(q + h * k3q, qd + h * k3v)
    q = q + h / 6 * (k1q + 2 * k2q + 2 * k3q + k4q)
    qd = qd + h / 6 * (k1v + 2 * k2v + 2 * k3v + k4v)
    return q, qd


def feedforward(row, q_d, qd_d, qdd_d):
    """tau_ff = M qdd_d + h + g + C qd_d (eq. 16), minus J^T [0, -W, 0] if the payload is known."""
    arm = arm_from_row(row)
    tau = (
        mass_matrix(q_d, arm) @ qdd_d + bias_torques(q_d, qd_d, arm)
        + gravity_torques(q_d, arm) + row[L.DAMPING : L.DAMPING + 3] * qd_d
    )  # fmt: skip
    if row[L.PAYLOAD_KNOWN] == 1.0:
        tau = tau - jacobian(q_d, arm).T @ np.array([0.0, -row[L.PAYLOAD_FORCE], 0.0])
    return tau


def simulate(row):
    """Run one case: (metrics (N_METRICS,), status, trajectory (N + 1, N_TRAJECTORY_COLUMNS))."""
    row = np.asarray(row, dtype=np.float64)
    arm = arm_from_row(row)
    Ts, N, n_sub = row[L.SAMPLING_TIME], int(row[L.N_SAMPLES]), int(row[L.N_SUB])
    Ir, lam = row[L.ROTOR_INERTIA : L.ROTOR_INERTIA + 3], row[L.POSITION_GAIN]
    hold = row[L.IMPULSE_MODE] == L.IMPULSE_HOLD
    h = Ts / n_sub
    col = {name: i for i, name in enumerate(L.TRAJECTORY_COLUMNS)}
    traj = np.full((N + 1, L.N_TRAJECTORY_COLUMNS), np.nan)

    _, q, qd, _ = desired_state(row, 0.0)
    err = np.zeros((N + 1, 3))
    corr, ff = np.zeros(3), np.zeros(3)
    with np.errstate(all="ignore"):
        for k in range(N + 1):
            t = k * Ts
            pose_d, q_d, qd_d, qdd_d = desired_state(row, t)
            pose = forward_kinematics(q, arm)
            err[k] = pose_d - pose
            traj[k, col["t"]] = t
            traj[k, col["x"] : col["x"] + 3] = pose
            traj[k, col["x_des"] : col["x_des"] + 3] = pose_d
            traj[k, col["q1"] : col["q1"] + 3] = q
            traj[k, col["q_des1"] : col["q_des1"] + 3] = q_d
            traj[k, col["qd1"] : col["qd1"] + 3] = qd
            traj[k, col["qd_des1"] : col["qd_des1"] + 3] = qd_d
            if k == N:
                break
            tau_ff = feedforward(row, q_d, qd_d, qdd_d)
            imp = Ir * ((qd_d - qd) + lam * (q_d - q))
            traj[k, col["tau_ff1"] : col["tau_ff1"] + 3] = tau_ff
            traj[k, col["impulse1"] : col["impulse1"] + 3] = imp
            corr += np.abs(imp)
            ff += np.abs(tau_ff) * Ts
            try:
                if hold:
                    tau = tau_ff + imp / Ts
                else:
                    tau = tau_ff
                    qd = qd + np.linalg.solve(mass_matrix(q, arm), imp)
                for i in range(n_sub):
                    disturbed = k * n_sub + i >= row[L.DISTURBANCE_STEP]
                    q, qd = rk4_step(row, q, qd, h, tau, disturbed)
            except np.linalg.LinAlgError:
                q = qd = np.full(3, np.nan)
            if not (np.all(np.isfinite(q)) and np.all(np.isfinite(qd))) or np.any(
                np.abs(qd) > L.DIVERGENCE_RATE
            ):
                return np.full(L.N_METRICS, np.nan), L.STATUS_DIVERGED, traj

        metrics = np.empty(L.N_METRICS)
        metrics[L.PEAK_ERR : L.PEAK_ERR + 3] = np.max(np.abs(err), axis=0)
        metrics[L.FINAL_ERR : L.FINAL_ERR + 3] = np.abs(err[N])
        metrics[L.RMS_ERR : L.RMS_ERR + 3] = np.sqrt(np.mean(err**2, axis=0))
        metrics[L.CORRECTION_IMPULSE : L.CORRECTION_IMPULSE + 3] = corr
        metrics[L.CORRECTION_IMPULSE + 3] = corr.sum()
        metrics[L.FEEDFORWARD_IMPULSE : L.FEEDFORWARD_IMPULSE + 3] = ff
        metrics[L.FEEDFORWARD_IMPULSE + 3] = ff.sum()
        metrics[L.TOTAL_IMPULSE] = corr.sum() + ff.sum()
        metrics[L.IMPULSE_RATIO] = corr.sum() / metrics[L.TOTAL_IMPULSE]
    return metrics, L.STATUS_OK, traj


def make_row(
    arm=YANG3R,
    start=(1.0, -0.35, 0.0),
    end=(0.3, 0.6, np.pi / 2),
    duration=2.0,
    profile=L.PROFILE_QUINTIC,
    elbow=1.0,
    sampling_time=0.005,
    n_samples=400,
    n_sub=5,
    rotor_inertia=None,
    position_gain=0.0,
    impulse_mode=L.IMPULSE_INSTANT,
    damping=(0.0, 0.0, 0.0),
    payload_force=20.0,
    payload_known=False,
    disturbance_step=None,
    disturbance_torque=(0.0, 0.0, 0.0),
    disturbance_force=(0.0, 0.0),
):
    """A parameter row (angles in radians); defaults = the paper's Table 1 case, W = 20 N unknown.

    ``rotor_inertia=None`` means the link inertias; ``disturbance_step=None`` means no
    disturbance (the step index n_samples * n_sub is never reached).
    """
    if rotor_inertia is None:
        rotor_inertia = arm.inertia
    if disturbance_step is None:
        disturbance_step = n_samples * n_sub
    row = np.zeros(L.N_PARAMS)
    row[L.LENGTH : L.LENGTH + 3] = arm.length
    row[L.CENTROID : L.CENTROID + 3] = arm.centroid
    row[L.MASS : L.MASS + 3] = arm.mass
    row[L.INERTIA : L.INERTIA + 3] = arm.inertia
    row[L.GRAVITY] = arm.gravity
    row[L.START : L.START + 3] = start
    row[L.END : L.END + 3] = end
    row[L.DURATION] = duration
    row[L.PROFILE] = profile
    row[L.ELBOW] = elbow
    row[L.SAMPLING_TIME] = sampling_time
    row[L.N_SAMPLES] = n_samples
    row[L.N_SUB] = n_sub
    row[L.ROTOR_INERTIA : L.ROTOR_INERTIA + 3] = rotor_inertia
    row[L.POSITION_GAIN] = position_gain
    row[L.IMPULSE_MODE] = impulse_mode
    row[L.DAMPING : L.DAMPING + 3] = damping
    row[L.PAYLOAD_FORCE] = payload_force
    row[L.PAYLOAD_KNOWN] = float(payload_known)
    row[L.DISTURBANCE_STEP] = disturbance_step
    row[L.DISTURBANCE_TORQUE : L.DISTURBANCE_TORQUE + 3] = disturbance_torque
    row[L.DISTURBANCE_FORCE : L.DISTURBANCE_FORCE + 2] = disturbance_force
    return row


if __name__ == "__main__":
    import time

    case = make_row()
    t0 = time.perf_counter()
    values, status, trajectory = simulate(case)
    elapsed = time.perf_counter() - t0
    print(f"status {status}, {trajectory.shape[0]} samples, {elapsed:.2f} s")
    for name, value in zip(L.METRIC_NAMES, values, strict=True):
        print(f"{name:22s} {value:.12g}")
