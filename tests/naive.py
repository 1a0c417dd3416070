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
namedtuple below (``YANG3R`` = Table 1, ``arm_of(case)`` from a case) or
``impulse_sweep.arm.Arm``. The drive and flexible joints (docs/model.md, section 10) are
written from their equations on a plain state vector (``drive_derivative``), with the
reference's own integrals of the resistive loss and the motor's work for the energy balance.
A case is a mapping of the engine's parameter blocks by name
(``case["loads"]["payload_force"]``), the field names of ``impulse_sweep.core.layout``;
``make_case`` builds one and ``blocks_of`` packs cases into the engine's arrays by name.
The controller uses the ``model`` arm, the simulated motion the ``plant`` arm.
"""

from collections import namedtuple

import numpy as np

from impulse_sweep.core import layout as L

Arm = namedtuple("Arm", "length centroid mass inertia gravity")
YANG3R = Arm((0.6, 0.5, 0.15), (0.25, 0.23, 0.1), (4.5, 3.8, 3.2), (1.0, 0.6, 0.1), 9.81)

# D[i, n] = d a_i / d q_n: link i turns with joints 1..i.
D = np.tril(np.ones((3, 3)))


def arm_of(case, which="plant"):
    """The ``Arm`` of a case: its ``model`` (the controller's) or its ``plant``."""
    a = case[which]
    return Arm(
        np.array([a[f"length{j}"] for j in (1, 2, 3)]),
        np.array([a[f"centroid{j}"] for j in (1, 2, 3)]),
        np.array([a[f"mass{j}"] for j in (1, 2, 3)]),
        np.array([a[f"inertia{j}"] for j in (1, 2, 3)]),
        float(a["gravity"]),
    )


def _vec(block, prefix, n=3):
    return np.array([block[f"{prefix}{j}"] for j in range(1, n + 1)], dtype=float)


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


def desired_state(case, t):
    """Desired (pose (3,), q_d, qd_d, qdd_d) at time t; for t >= T the end pose, at rest."""
    arm, task = arm_of(case, "model"), case["task"]
    start = np.array([task["start_x"], task["start_y"], task["start_phi"]])
    end = np.array([task["end_x"], task["end_y"], task["end_phi"]])
    T = task["duration"]
    if t >= T:
        s, ds, dds = 1.0, 0.0, 0.0
    else:
        s, ds, dds = time_scaling(t / T, task["profile"])
    pose = start + s * (end - start)
    V = ds / T * (end - start)
    A = dds / T**2 * (end - start)
    try:
        q = inverse_kinematics(*pose, arm, task["elbow"])
    except ValueError as err:
        raise ValueError(f"desired path fails at t = {t}: {err}") from None
    J = jacobian(q, arm)
    qd = np.linalg.solve(J, V)
    qdd = np.linalg.solve(J, A - jacobian_dot_qd(q, qd, arm))
    return pose, q, qd, qdd


# ---------------------------------------------------------------- simulation


def plant_acceleration(case, q, qd, tau, disturbed):
    """qdd from M qdd + h + g = tau + J^T [Fx, Fy, 0] - C qd + tau_d (eqs. 15-19), the plant."""
    arm, loads = arm_of(case, "plant"), case["loads"]
    force = np.array([0.0, -loads["payload_force"], 0.0])
    tau_d = np.zeros(3)
    if disturbed:
        force[:2] += _vec(loads, "disturbance_force", 2)
        tau_d = _vec(loads, "disturbance_torque")
    C = _vec(loads, "C")
    rhs = (
        tau + jacobian(q, arm).T @ force - C * qd + tau_d
        - bias_torques(q, qd, arm) - gravity_torques(q, arm)
    )  # fmt: skip
    return np.linalg.solve(mass_matrix(q, arm), rhs)


def rk4_step(case, q, qd, h, tau, disturbed):
    """One classic RK4 step of (q, qd)' = (qd, qdd) under constant tau and disturbance state."""

    def f(q_, qd_):
        return plant_acceleration(case, q_, qd_, tau, disturbed)

    k1q, k1v = qd, f(q, qd)
    k2q, k2v = qd + h / 2 * k1v, f(q + h / 2 * k1q, qd + h / 2 * k1v)
    k3q, k3v = qd + h / 2 * k2v, f(q + h / 2 * k2q, qd + h / 2 * k2v)
    k4q, k4v = qd + h * k3v, f(q + h * k3q, qd + h * k3v)
    q = q + h / 6 * (k1q + 2 * k2q + 2 * k3q + k4q)
    qd = qd + h / 6 * (k1v + 2 * k2v + 2 * k3v + k4v)
    return q, qd


def feedforward(case, q_d, qd_d, qdd_d):
    """tau_ff = M qdd_d + h + g + C qd_d (eq. 16) of the model, minus J^T [0, -W, 0] if known."""
    arm, loads = arm_of(case, "model"), case["loads"]
    tau = (
        mass_matrix(q_d, arm) @ qdd_d + bias_torques(q_d, qd_d, arm)
        + gravity_torques(q_d, arm) + _vec(loads, "C") * qd_d
    )  # fmt: skip
    if loads["payload_known"] == 1.0:
        tau = tau - jacobian(q_d, arm).T @ np.array([0.0, -loads["payload_force"], 0.0])
    return tau


def torque_law(case, q, qd, q_d, qd_d, qdd_d, tau_ff, error_sum):
    """The torque a torque law holds over the interval (docs/controllers.md).

    feedforward: tau_ff; pid: tau_ff + kp e + kd e_dot + ki error_sum; computed torque, with
    the model: M(q) (qdd_d + 2 zeta omega e_dot + omega^2 e) + h(q, qd) + g(q) + C qd, minus
    J^T [0, -W, 0] where the payload is known.
    """
    law, loads = case["law"], case["loads"]
    e, e_dot = q_d - q, qd_d - qd
    if law["law"] == L.LAW_FEEDFORWARD:
        return tau_ff
    if law["law"] == L.LAW_PID:
        return tau_ff + (
            _vec(law, "kp") * e + _vec(law, "kd") * e_dot + _vec(law, "ki") * error_sum
        )
    if law["law"] == L.LAW_COMPUTED_TORQUE:
        arm = arm_of(case, "model")
        omega, zeta = _vec(law, "omega"), _vec(law, "zeta")
        ref = qdd_d + 2 * zeta * omega * e_dot + omega**2 * e
        tau = (
            mass_matrix(q, arm) @ ref + bias_torques(q, qd, arm) + gravity_torques(q, arm)
            + _vec(loads, "C") * qd
        )  # fmt: skip
        if loads["payload_known"] == 1.0:
            tau = tau - jacobian(q, arm).T @ np.array([0.0, -loads["payload_force"], 0.0])
        return tau
    raise ValueError(f"unknown law {law['law']}")


# ---------------------------------------------------------------- the drive and the joint
# docs/model.md, section 10, written from the equations: the state is a plain vector
# y = (q, qd, [theta, theta_dot if flexible], [i (3), electrical energy, and the reference's
# own integrals of R i^2 and tau_m w if a DC motor]); every joint carries a current slot, used
# where L > 0.


def drive_of(case):
    """The drive of a case at the link side: a dict of flags and 3-vectors."""
    d = case["drive"]
    n = _vec(d, "gear_ratio")
    stiffness = _vec(d, "stiffness")
    limit = float(d["voltage_limit"])
    return {
        "dc": d["drive_model"] == L.DRIVE_DC_MOTOR,
        "flexible": bool(np.all(np.isfinite(stiffness))),
        "n": n,
        "B": n**2 * _vec(d, "drive_rotor_inertia"),
        "b": n**2 * _vec(d, "friction"),
        "kt": _vec(d, "torque_constant"),
        "kb": _vec(d, "back_emf"),
        "R": _vec(d, "resistance"),
        "L": _vec(d, "inductance"),
        "vmax": limit if np.isfinite(limit) else np.inf,
        "k": stiffness,
        "d": _vec(d, "joint_damping"),
    }


def _slices(drive):
    """Where q, qd, theta, theta_dot, i, the energy and the reference's integrals sit in y."""
    m = 12 if drive["flexible"] else 6
    return {
        "q": slice(0, 3), "qd": slice(3, 6), "theta": slice(6, 9), "theta_dot": slice(9, 12),
        "i": slice(m, m + 3), "energy": m + 3, "resistive": m + 4, "work": m + 5,
        "size": m + 6 if drive["dc"] else m,
    }  # fmt: skip


def motor_rate(drive, y):
    """The rate the motor turns at, link side: theta_dot (flexible) or qd."""
    at = _slices(drive)
    return y[at["theta_dot"]] if drive["flexible"] else y[at["qd"]]


def motor_current(drive, y, V):
    """i: the state's where L > 0, else the current that follows V at once."""
    at = _slices(drive)
    w = motor_rate(drive, y)
    follows = (V - drive["kb"] * drive["n"] * w) / drive["R"]
    return np.where(drive["L"] > 0, y[at["i"]], follows)


def drive_derivative(case, y, command, disturbed):
    """dy/dt under the held command (torque, or voltage for a DC motor)."""
    drive = drive_of(case)
    at = _slices(drive)
    arm, loads = arm_of(case, "plant"), case["loads"]
    q, qd = y[at["q"]], y[at["qd"]]
    force = np.array([0.0, -loads["payload_force"], 0.0])
    tau_d = np.zeros(3)
    if disturbed:
        force[:2] += _vec(loads, "disturbance_force", 2)
        tau_d = _vec(loads, "disturbance_torque")
    # What acts on the links besides the joints' torque: tip force, damping C, disturbance.
    ext = jacobian(q, arm).T @ force - _vec(loads, "C") * qd + tau_d
    bias = bias_torques(q, qd, arm) + gravity_torques(q, arm)
    dy = np.zeros(at["size"])
    dy[at["q"]] = qd
    w = motor_rate(drive, y)
    if drive["dc"]:
        V = command
        i = motor_current(drive, y, V)
        back = drive["kb"] * drive["n"] * w
        L_ = np.where(drive["L"] > 0, drive["L"], 1.0)
        dy[at["i"]] = np.where(drive["L"] > 0, (V - drive["R"] * i - back) / L_, 0.0)
        tau_m = drive["n"] * drive["kt"] * i
        dy[at["energy"]] = V @ i
        dy[at["resistive"]] = drive["R"] @ (i * i)
        dy[at["work"]] = tau_m @ w
    else:
        tau_m = command
    if drive["flexible"]:
        theta, theta_dot = y[at["theta"]], y[at["theta_dot"]]
        spring = drive["k"] * (theta - q) + drive["d"] * (theta_dot - qd)
        dy[at["qd"]] = np.linalg.solve(mass_matrix(q, arm), spring + ext - bias)
        dy[at["theta"]] = theta_dot
        dy[at["theta_dot"]] = (tau_m - drive["b"] * theta_dot - spring) / drive["B"]
    else:
        M = mass_matrix(q, arm) + np.diag(drive["B"])
        dy[at["qd"]] = np.linalg.solve(M, tau_m - drive["b"] * qd + ext - bias)
    return dy


def drive_rk4_step(case, y, h, command, disturbed):
    """One classic RK4 step of the whole state."""
    k1 = drive_derivative(case, y, command, disturbed)
    k2 = drive_derivative(case, y + h / 2 * k1, command, disturbed)
    k3 = drive_derivative(case, y + h / 2 * k2, command, disturbed)
    k4 = drive_derivative(case, y + h * k3, command, disturbed)
    return y + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)


def start_state(case, q, qd):
    """q, qd; flexible: the springs hold the plant and payload at rest; DC: so do the currents."""
    drive = drive_of(case)
    at = _slices(drive)
    arm = arm_of(case, "plant")
    y = np.zeros(at["size"])
    y[at["q"]], y[at["qd"]] = q, qd
    weight = np.array([0.0, -case["loads"]["payload_force"], 0.0])
    hold = gravity_torques(q, arm) - jacobian(q, arm).T @ weight
    if drive["flexible"]:
        y[at["theta"]] = q + hold / drive["k"]
        y[at["theta_dot"]] = qd
    if drive["dc"]:
        y[at["i"]] = np.where(drive["L"] > 0, hold / (drive["n"] * drive["kt"]), 0.0)
    return y


def mechanical_energy(case, y):
    """Links' kinetic and potential energy, the rotors' kinetic energy and the springs'."""
    drive, arm = drive_of(case), arm_of(case, "plant")
    at = _slices(drive)
    q, qd = y[at["q"]], y[at["qd"]]
    energy = kinetic_energy(q, qd, arm) + potential_energy(q, arm)
    w = motor_rate(drive, y)
    energy += 0.5 * drive["B"] @ (w * w)
    if drive["flexible"]:
        stretch = y[at["theta"]] - q
        energy += 0.5 * drive["k"] @ (stretch * stretch)
    return energy


def simulate(case, extras=None):
    """Run one case: (metrics (N_METRICS,), status, trajectory (N + 1, N_TRAJECTORY_COLUMNS)).

    With a dict `extras`, also fills it with the final state "y" and, for a DC motor, the
    integrals "resistive" (of sum R i^2) and "work" (of sum tau_m w) and the state "start".
    """
    plant, sim, law = arm_of(case, "plant"), case["sim"], case["law"]
    drive = drive_of(case)
    at = _slices(drive)
    Ts, N, n_sub = sim["sampling_time"], int(sim["n_samples"]), int(sim["n_sub"])
    Ir, lam = _vec(law, "rotor_inertia"), law["position_gain"]
    hold = law["impulse_mode"] == L.IMPULSE_HOLD
    h = Ts / n_sub
    col = {name: i for i, name in enumerate(L.TRAJECTORY_COLUMNS)}
    traj = np.full((N + 1, L.N_TRAJECTORY_COLUMNS), np.nan)

    _, q0, qd0, _ = desired_state(case, 0.0)
    y = start_state(case, q0, qd0)
    if extras is not None:
        extras["start"] = y.copy()
    error_sum = np.zeros(3)
    err = np.zeros((N + 1, 3))
    corr, ff = np.zeros(3), np.zeros(3)
    peak = np.zeros(3)
    momentum = 0.0  # sum over the sampling instants of |M_plant(q_d) qd_d|, all joints
    with np.errstate(all="ignore"):
        for k in range(N + 1):
            t = k * Ts
            q, qd = y[at["q"]], y[at["qd"]]
            pose_d, q_d, qd_d, qdd_d = desired_state(case, t)
            pose = forward_kinematics(q, plant)
            err[k] = pose_d - pose
            traj[k, col["t"]] = t
            traj[k, col["x"] : col["x"] + 3] = pose
            traj[k, col["x_des"] : col["x_des"] + 3] = pose_d
            traj[k, col["q1"] : col["q1"] + 3] = q
            traj[k, col["q_des1"] : col["q_des1"] + 3] = q_d
            traj[k, col["qd1"] : col["qd1"] + 3] = qd
            traj[k, col["qd_des1"] : col["qd_des1"] + 3] = qd_d
            if drive["flexible"]:
                traj[k, col["theta1"] : col["theta1"] + 3] = y[at["theta"]]
            if drive["dc"]:
                traj[k, col["current1"] : col["current1"] + 3] = np.where(
                    drive["L"] > 0, y[at["i"]], np.nan
                )
            if k == N:
                break
            # The controller knows the drive: B qdd_d + b qd_d in the feedforward.
            tau_ff = feedforward(case, q_d, qd_d, qdd_d) + drive["B"] * qdd_d + drive["b"] * qd_d
            if law["law"] == L.LAW_IMPULSE:
                imp = Ir * ((qd_d - qd) + lam * (q_d - q))
            else:  # a torque law, held over the interval; its effort is (tau - tau_ff) Ts
                error_sum = error_sum + (q_d - q) * Ts
                tau = torque_law(case, q, qd, q_d, qd_d, qdd_d, tau_ff, error_sum)
                if law["law"] == L.LAW_COMPUTED_TORQUE:  # with M + diag(B), and b qd
                    e, e_dot = q_d - q, qd_d - qd
                    omega, zeta = _vec(law, "omega"), _vec(law, "zeta")
                    ref = qdd_d + 2 * zeta * omega * e_dot + omega**2 * e
                    tau = tau + drive["B"] * ref + drive["b"] * qd
                imp = (tau - tau_ff) * Ts
            traj[k, col["tau_ff1"] : col["tau_ff1"] + 3] = tau_ff
            traj[k, col["impulse1"] : col["impulse1"] + 3] = imp
            corr += np.abs(imp)
            ff += np.abs(tau_ff) * Ts
            momentum += np.abs(mass_matrix(q_d, plant) @ qd_d).sum()
            try:
                if law["law"] != L.LAW_IMPULSE:
                    pass  # tau set by the torque law
                elif hold:
                    tau = tau_ff + imp / Ts
                else:
                    tau = tau_ff
                    if drive["dc"]:
                        raise ValueError("instant impulse with a DC motor")
                    if drive["flexible"]:  # on the rotors
                        y[at["theta_dot"]] = y[at["theta_dot"]] + imp / drive["B"]
                    else:
                        M = mass_matrix(q, plant) + np.diag(drive["B"])
                        y[at["qd"]] = qd + np.linalg.solve(M, imp)
                command = tau
                if drive["dc"]:  # the voltage that gives tau at the measured rate
                    w = motor_rate(drive, y)
                    V = drive["R"] * tau / (drive["n"] * drive["kt"]) + drive["kb"] * drive["n"] * w
                    command = np.clip(V, -drive["vmax"], drive["vmax"])
                    traj[k, col["voltage1"] : col["voltage1"] + 3] = command
                    traj[k, col["current1"] : col["current1"] + 3] = motor_current(
                        drive, y, command
                    )
                for i in range(n_sub):
                    disturbed = k * n_sub + i >= case["loads"]["disturbance_step"]
                    if drive["dc"]:
                        peak = np.maximum(peak, np.abs(motor_current(drive, y, command)))
                    y = drive_rk4_step(case, y, h, command, disturbed)
                    if drive["dc"]:
                        peak = np.maximum(peak, np.abs(motor_current(drive, y, command)))
            except np.linalg.LinAlgError:
                y = np.full_like(y, np.nan)
            rates = np.concatenate(
                [y[at["qd"]], y[at["theta_dot"]] if drive["flexible"] else []]
            )
            if not np.all(np.isfinite(y)) or np.any(np.abs(rates) > L.DIVERGENCE_RATE):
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
        metrics[L.PEAK_CURRENT : L.PEAK_CURRENT + 3] = peak if drive["dc"] else np.nan
        metrics[L.ELECTRICAL_ENERGY] = y[at["energy"]] if drive["dc"] else np.nan
        metrics[L.DESIRED_MOMENTUM] = momentum
        metrics[L.IMPULSE_RATIO_PAPER] = corr.sum() / momentum
    if extras is not None:
        extras["y"] = y
        if drive["dc"]:
            extras["resistive"], extras["work"] = y[at["resistive"]], y[at["work"]]
    return metrics, L.STATUS_OK, traj


def _arm_fields(arm):
    fields = {"gravity": float(arm.gravity)}
    for name in ("length", "centroid", "mass", "inertia"):
        fields.update({f"{name}{j + 1}": float(v) for j, v in enumerate(getattr(arm, name))})
    return fields


def blocks_of(cases):
    """The engine's parameter blocks (layout.Blocks of (field, case) arrays) of some cases.

    Packed by field name: a field the layout has and a case lacks is a KeyError.
    """
    cases = list(cases)
    return L.Blocks(
        *(
            np.array([[float(c[block][f]) for c in cases] for f in fields])
            for block, fields in zip(L.Blocks._fields, L.BLOCK_FIELDS, strict=True)
        )
    )


def make_case(
    arm=YANG3R,
    plant=None,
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
    law=L.LAW_IMPULSE,
    kp=(0.0, 0.0, 0.0),
    kd=(0.0, 0.0, 0.0),
    ki=(0.0, 0.0, 0.0),
    omega=(0.0, 0.0, 0.0),
    zeta=(1.0, 1.0, 1.0),
    damping=(0.0, 0.0, 0.0),
    payload_force=20.0,
    payload_known=False,
    disturbance_step=None,
    disturbance_torque=(0.0, 0.0, 0.0),
    disturbance_force=(0.0, 0.0),
    drive_model=L.DRIVE_IDEAL,
    gear_ratio=(1.0, 1.0, 1.0),
    motor_inertia=None,
    friction=(0.0, 0.0, 0.0),
    torque_constant=(np.nan,) * 3,
    back_emf=(np.nan,) * 3,
    resistance=(np.nan,) * 3,
    inductance=(0.0, 0.0, 0.0),
    voltage_limit=np.nan,
    stiffness=(np.nan,) * 3,
    joint_damping=(0.0, 0.0, 0.0),
):
    """A case (angles in radians); defaults = the paper's Table 1 case, W = 20 N unknown.

    ``plant=None`` means the model ``arm``; ``rotor_inertia=None`` means B = n^2 J_m where
    ``motor_inertia`` (J_m) is given, else the model's link inertias; ``disturbance_step=None``
    means no disturbance (never reached). The drive: ideal, n = 1, no rotor, rigid joints
    (NaN stiffness), no voltage limit (NaN).
    """
    if rotor_inertia is None:
        if motor_inertia is None:
            rotor_inertia = arm.inertia
        else:
            rotor_inertia = np.asarray(gear_ratio, float) ** 2 * np.asarray(motor_inertia, float)
    if motor_inertia is None:
        motor_inertia = (0.0, 0.0, 0.0)
    if disturbance_step is None:
        disturbance_step = n_samples * n_sub

    def vec(prefix, values):
        return {f"{prefix}{j + 1}": float(v) for j, v in enumerate(values)}

    return {
        "task": {
            "start_x": start[0], "start_y": start[1], "start_phi": start[2],
            "end_x": end[0], "end_y": end[1], "end_phi": end[2],
            "duration": duration, "profile": profile, "elbow": elbow,
        },
        "model": _arm_fields(arm),
        "plant": _arm_fields(arm if plant is None else plant),
        "law": {
            "law": law, "impulse_mode": impulse_mode,
            **vec("rotor_inertia", rotor_inertia), "position_gain": position_gain,
            **vec("kp", kp), **vec("kd", kd), **vec("ki", ki),
            **vec("omega", omega), **vec("zeta", zeta),
        },
        "loads": {
            **vec("C", damping), "payload_force": payload_force,
            "payload_known": float(payload_known), "disturbance_step": disturbance_step,
            **vec("disturbance_torque", disturbance_torque),
            **vec("disturbance_force", disturbance_force),
        },
        "sim": {"sampling_time": sampling_time, "n_samples": n_samples, "n_sub": n_sub},
        "drive": {
            "drive_model": drive_model, **vec("gear_ratio", gear_ratio),
            **vec("drive_rotor_inertia", motor_inertia), **vec("friction", friction),
            **vec("torque_constant", torque_constant), **vec("back_emf", back_emf),
            **vec("resistance", resistance), **vec("inductance", inductance),
            "voltage_limit": float(voltage_limit), **vec("stiffness", stiffness),
            **vec("joint_damping", joint_damping),
        },
    }  # fmt: skip


if __name__ == "__main__":
    import time

    case = make_case()
    t0 = time.perf_counter()
    values, status, trajectory = simulate(case)
    elapsed = time.perf_counter() - t0
    print(f"status {status}, {trajectory.shape[0]} samples, {elapsed:.2f} s")
    for name, value in zip(L.METRIC_NAMES, values, strict=True):
        print(f"{name:22s} {value:.12g}")


def case_of(blocks, i):
    """Lane i of the engine's blocks as a case mapping (the inverse of ``blocks_of``)."""
    return {
        block: dict(zip(fields, np.asarray(arrays[:, i], dtype=float), strict=True))
        for block, fields, arrays in zip(L.Blocks._fields, L.BLOCK_FIELDS, blocks, strict=True)
    }
