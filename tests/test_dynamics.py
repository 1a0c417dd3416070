"""Joint-space dynamics of the public API (issue 2, sections 1, 3 and 8).

M(q), h(q, qd) and g(q) are checked three ways: structural properties (M symmetric positive
definite), the plain-NumPy reference in ``tests/naive.py``, and a derivation done here from
nothing but the Lagrangian L = T - V written in terms of the link centroids:

* T(q, qd) = sum_j 1/2 m_j |v_cj|^2 + 1/2 I_j w_j^2, with the centroid velocities v_cj obtained
  by complex-step differentiation of the centroid positions along qd (exact to rounding, no
  truncation error) and w_j = qd_1 + ... + qd_j;
* M = Hessian of T in qd, by a central mixed difference with unit steps (exact: T is quadratic
  in qd);
* g = grad V, V = g0 sum_j m_j y_cj, by a 5-point central difference;
* h_i = sum_jk (dM_ij/dq_k - 1/2 dM_jk/dq_i) qd_j qd_k (Christoffel symbols of the first kind,
  i.e. d/dt dT/dqd - dT/dq at qdd = 0), with dM/dq by a 5-point central difference of the
  finite-difference M above.
"""

import naive
import numpy as np
import pytest
from conftest import arms, joint_angles, joint_rates
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.testing import assert_allclose

from impulse_sweep.arm import YANG3R, Arm
from impulse_sweep.dynamics import bias_torques, forward_dynamics, gravity_torques, mass_matrix

FD_STEP = 1e-3  # 5-point stencil step in q (rad): truncation ~ step^4 / 30 ~ 3e-14 relative


# ---------------------------------------------------------------- derivation from the Lagrangian


def centroid_positions(q, arm):
    """(3, 2) centroid positions of the links; works for complex q (complex step)."""
    a = np.cumsum(q)
    u = np.stack([np.cos(a), np.sin(a)], axis=1)  # u[j] = (cos a_j, sin a_j)
    ln, r = arm.length, arm.centroid
    return np.array(
        [
            r[0] * u[0],
            ln[0] * u[0] + r[1] * u[1],
            ln[0] * u[0] + ln[1] * u[1] + r[2] * u[2],
        ]
    )


def kinetic_energy(q, qd, arm):
    """T(q, qd); centroid velocities by complex step: Im p(q + i e qd) / e = dp/dq qd exactly."""
    eps = 1e-30
    v = np.imag(centroid_positions(np.asarray(q) + 1j * eps * np.asarray(qd), arm)) / eps
    w = np.cumsum(qd)  # absolute link rates
    return sum(
        0.5 * arm.mass[j] * (v[j] @ v[j]) + 0.5 * arm.inertia[j] * w[j] ** 2 for j in range(3)
    )


def potential_energy(q, arm):
    """V(q) = g0 sum_j m_j y_cj: gravity along -y, zero at the base height."""
    heights = centroid_positions(q, arm)[:, 1]
    return arm.gravity * sum(m * y for m, y in zip(arm.mass, heights, strict=True))


def derivative(f, x, k, step=FD_STEP):
    """d f / d x_k by the 5-point central difference (f may return arrays)."""
    e = np.zeros(3)
    e[k] = step
    return (-f(x + 2 * e) + 8 * f(x + e) - 8 * f(x - e) + f(x - 2 * e)) / (12 * step)


def lagrangian_mass_matrix(q, arm):
    """M_ab = d2 T / dqd_a dqd_b by the mixed central difference with unit steps (exact)."""
    E = np.eye(3)
    M = np.empty((3, 3))
    for a in range(3):
        for b in range(3):
            M[a, b] = (
                kinetic_energy(q, E[a] + E[b], arm)
                - kinetic_energy(q, E[a] - E[b], arm)
                - kinetic_energy(q, -E[a] + E[b], arm)
                + kinetic_energy(q, -E[a] - E[b], arm)
            ) / 4.0
    return M


def lagrangian_gravity(q, arm):
    return np.array([derivative(lambda x: potential_energy(x, arm), q, k) for k in range(3)])


def lagrangian_bias(q, qd, arm):
    """h = d/dt (M qd) - dT/dq at qdd = 0, from the Christoffel symbols of dM/dq."""
    dM = np.array([derivative(lambda x: lagrangian_mass_matrix(x, arm), q, k) for k in range(3)])
    mdot_qd = np.einsum("kij,j,k->i", dM, qd, qd)  # (sum_k dM/dq_k qd_k) qd
    dT_dq = 0.5 * np.einsum("ijk,j,k->i", dM, qd, qd)
    return mdot_qd - dT_dq


# ---------------------------------------------------------------- scales for absolute tolerances


def inertia_scale(arm):
    """Upper bound of |M_ij|: every point mass at full reach, plus all inertias."""
    reach = sum(arm.length)
    return sum(arm.mass) * reach**2 + sum(arm.inertia)


def gravity_scale(arm):
    """Upper bound of |g_i| (N m); 1 when gravity is 0 so atol stays meaningful."""
    return max(arm.gravity * sum(arm.mass) * sum(arm.length), 1.0)


# ---------------------------------------------------------------- M symmetric positive definite


@settings(deadline=None, max_examples=200)
@given(q=joint_angles, arm=arms)
def test_mass_matrix_symmetric_positive_definite(q, arm):
    M = mass_matrix(q, arm)
    # Symmetry is structural (M = L^T D L); allow only rounding of the sums, 1e-14 relative.
    assert_allclose(M, M.T, rtol=1e-14, atol=1e-14 * inertia_scale(arm))
    # Positive definite with a certified margin: M = sum_j m_j G_j^T G_j + R with R the rotational
    # part sum_j I_j d_j d_j^T (d_j = e_1 + ... + e_j), so lambda_min(M) >= lambda_min(R) > 0.
    d = np.tril(np.ones((3, 3)))
    R = sum(arm.inertia[j] * np.outer(d[j], d[j]) for j in range(3))
    lower = np.linalg.eigvalsh(R)[0]
    assert lower > 0.0
    # 1e-12 relative slack: eigvalsh rounding relative to the matrix scale.
    assert np.linalg.eigvalsh(M)[0] >= lower - 1e-12 * inertia_scale(arm)
    np.linalg.cholesky(M)  # raises LinAlgError if not positive definite


def test_mass_matrix_yang3r_stretched_by_hand():
    """At q = 0 (arm straight along +x) M has the textbook parallel-axis closed form."""
    ln, r, m, inertia = YANG3R.length, YANG3R.centroid, YANG3R.mass, YANG3R.inertia
    # Distances of each centroid from joints 1, 2, 3 with the arm stretched.
    d1 = [r[0], ln[0] + r[1], ln[0] + ln[1] + r[2]]
    d2 = [None, r[1], ln[1] + r[2]]
    d3 = [None, None, r[2]]
    expected = np.empty((3, 3))
    for a, da in enumerate((d1, d2, d3)):
        for b, db in enumerate((d1, d2, d3)):
            j0 = max(a, b)  # only links beyond both joints move with both
            expected[a, b] = sum(m[j] * da[j] * db[j] + inertia[j] for j in range(j0, 3))
    # Closed form vs closed form: only rounding differs, 1e-13 relative.
    assert_allclose(mass_matrix(np.zeros(3)), expected, rtol=1e-13, atol=0.0)


# ---------------------------------------------------------------- against tests/naive.py


@settings(deadline=None, max_examples=100)
@given(q=joint_angles, qd=joint_rates, arm=arms)
def test_model_terms_match_reference(q, qd, arm):
    # Two exact formulas of one model: agreement to rounding, 1e-12 of each term's scale (entries
    # of M, h, g cross zero, so the absolute part is what binds near those crossings).
    m_scale = inertia_scale(arm)
    assert_allclose(
        mass_matrix(q, arm), naive.mass_matrix(q, arm), rtol=1e-12, atol=1e-12 * m_scale
    )
    assert_allclose(
        bias_torques(q, qd, arm),
        naive.bias_torques(q, qd, arm),
        rtol=1e-12,
        atol=1e-12 * m_scale * (qd @ qd) + 1e-300,  # + floor: qd @ qd may underflow
    )
    assert_allclose(
        gravity_torques(q, arm),
        naive.gravity_torques(q, arm),
        rtol=1e-12,
        atol=1e-12 * gravity_scale(arm),
    )


# ---------------------------------------------------------------- against the Lagrangian


@settings(deadline=None, max_examples=60)
@given(q=joint_angles, arm=arms)
def test_mass_matrix_is_hessian_of_kinetic_energy(q, arm):
    # The unit-step mixed difference is exact for a quadratic form: only rounding remains, and
    # T(e_a + e_b) is formed from squares of size ~ inertia_scale, so 1e-12 of that scale.
    assert_allclose(
        mass_matrix(q, arm),
        lagrangian_mass_matrix(q, arm),
        rtol=1e-12,
        atol=1e-12 * inertia_scale(arm),
    )


@settings(deadline=None, max_examples=60)
@given(q=joint_angles, arm=arms)
def test_gravity_torques_are_gradient_of_potential(q, arm):
    # 5-point stencil at step 1e-3: truncation ~1e-14 and rounding ~eps/step ~ 2e-13 of the
    # potential's scale; 1e-9 of gravity_scale leaves ample room for both.
    assert_allclose(
        gravity_torques(q, arm),
        lagrangian_gravity(q, arm),
        rtol=1e-9,
        atol=1e-9 * gravity_scale(arm),
    )


@settings(deadline=None, max_examples=40)
@given(q=joint_angles, qd=joint_rates, arm=arms)
def test_bias_torques_from_christoffel_symbols(q, qd, arm):
    # dM/dq by a 5-point stencil of the (exact) Hessian M: truncation ~1e-14, rounding ~1e-13 of
    # inertia_scale; times |qd|^2 for the quadratic form. 1e-9 relative to that scale.
    assert_allclose(
        bias_torques(q, qd, arm),
        lagrangian_bias(q, qd, arm),
        rtol=1e-9,
        atol=1e-9 * inertia_scale(arm) * max(qd @ qd, 1.0),
    )


def test_gravity_torques_by_hand():
    """Arm straight along +x: moment arms are the centroid distances; straight up: zero torque."""
    ln, r, m, g0 = YANG3R.length, YANG3R.centroid, YANG3R.mass, YANG3R.gravity
    expected = g0 * np.array(
        [
            m[0] * r[0] + m[1] * (ln[0] + r[1]) + m[2] * (ln[0] + ln[1] + r[2]),
            m[1] * r[1] + m[2] * (ln[1] + r[2]),
            m[2] * r[2],
        ]
    )
    # Same sums in another order: rounding only, 1e-13 relative.
    assert_allclose(gravity_torques(np.zeros(3)), expected, rtol=1e-13, atol=0.0)
    # cos(pi/2) ~ 6e-17, so the "zero" torques are ~1e-15 N m.
    assert_allclose(
        gravity_torques(np.array([np.pi / 2, 0.0, 0.0])), np.zeros(3), rtol=0.0, atol=1e-13
    )


@settings(deadline=None, max_examples=60)
# |c| >= 0.01: c^2 of a tiny c would underflow, which is not what this test is about.
@given(q=joint_angles, qd=joint_rates, arm=arms, c=st.floats(0.01, 3.0) | st.floats(-3.0, -0.01))
def test_bias_torques_quadratic_in_rates_and_passive(q, qd, arm, c):
    scale = 1e-12 * inertia_scale(arm) * max(qd @ qd, 1.0)  # rounding of the quadratic form
    h = bias_torques(q, qd, arm)
    # h(q, c qd) = c^2 h(q, qd): rounding only, 1e-12 relative to the quadratic form's scale.
    assert_allclose(bias_torques(q, c * qd, arm), c * c * h, rtol=1e-12, atol=scale * c * c)
    # No gravity in h, and h(q, 0) = 0 exactly.
    assert np.array_equal(bias_torques(q, np.zeros(3), arm), np.zeros(3))
    # Passivity (Mdot - 2C skew): qd^T h = 1/2 qd^T Mdot qd, Mdot by a 5-point stencil in time
    # (truncation ~ (1e-5)^4, rounding ~ eps / 1e-5 ~ 2e-11 of the scale): 1e-8 of the scale.
    dt = 1e-5
    mdot = (
        -mass_matrix(q + 2 * dt * qd, arm)
        + 8 * mass_matrix(q + dt * qd, arm)
        - 8 * mass_matrix(q - dt * qd, arm)
        + mass_matrix(q - 2 * dt * qd, arm)
    ) / (12 * dt)
    assert_allclose(
        qd @ h,
        0.5 * qd @ mdot @ qd,
        rtol=1e-8,
        atol=1e-8 * inertia_scale(arm) * max((qd @ qd) ** 1.5, 1.0),
    )


# ---------------------------------------------------------------- forward dynamics


@settings(deadline=None, max_examples=100)
@given(
    q=joint_angles,
    qd=joint_rates,
    tau=st.tuples(*[st.floats(-200.0, 200.0)] * 3).map(np.array),
    arm=arms,
)
def test_forward_dynamics_satisfies_equation_of_motion(q, qd, tau, arm):
    qdd = forward_dynamics(q, qd, tau, arm)
    lhs = mass_matrix(q, arm) @ qdd + bias_torques(q, qd, arm) + gravity_torques(q, arm)
    # Residual of a 3x3 solve: rounding times cond(M) stays far below 1e-9 of the torque scale
    # (tau, h and g together); the random arms keep cond(M) below ~1e7.
    torque_scale = np.abs(tau).sum() + inertia_scale(arm) * (qd @ qd) + gravity_scale(arm)
    assert_allclose(lhs, tau, rtol=1e-9, atol=1e-9 * torque_scale)
    # And the reference's np.linalg.solve gives the same accelerations: both are backward stable,
    # so they agree to cond(M) * eps relative to |qdd|'s scale.
    expected = naive.forward_dynamics(q, qd, tau, arm)
    assert_allclose(qdd, expected, rtol=1e-8, atol=1e-8 * np.abs(expected).max())


def test_forward_dynamics_holds_still_under_gravity_torques():
    q = np.array([0.4, -1.1, 0.7])
    qdd = forward_dynamics(q, np.zeros(3), gravity_torques(q))
    # tau = g(q) at rest balances gravity: qdd is rounding, ~1e-15 rad/s^2.
    assert_allclose(qdd, np.zeros(3), rtol=0.0, atol=1e-12)


# ---------------------------------------------------------------- API contract


def test_shape_errors_and_arm_validation():
    with pytest.raises(ValueError):
        mass_matrix(np.zeros(2))
    with pytest.raises(ValueError):
        bias_torques(np.zeros(3), np.zeros(4))
    with pytest.raises(ValueError):
        forward_dynamics(np.zeros(3), np.zeros(3), np.zeros((3, 1)))
    good = dict(length=(1, 1, 1), centroid=(0.5, 0.5, 0.5), mass=(1, 1, 1), inertia=(1, 1, 1))
    Arm(**good)
    for field, value in [
        ("length", (1, 0, 1)),
        ("mass", (1, -1, 1)),
        ("inertia", (0, 1, 1)),
        ("centroid", (0.5, 1.5, 0.5)),
        ("centroid", (-0.1, 0.5, 0.5)),
        ("length", (1, 1)),
    ]:
        with pytest.raises(ValueError):
            Arm(**{**good, field: value})


@settings(deadline=None, max_examples=30)
@given(arm=arms, seed=st.integers(0, 2**32 - 1))
def test_lane_accelerations_equal_the_scalar_form(arm, seed):
    # The engine's vectorized accelerations_lanes writes out the formulas of
    # joint_accelerations (which forward_dynamics uses); both must give the same qdd.
    from impulse_sweep.core import dynamics as core

    rng = np.random.default_rng(seed)
    n = 19  # more than one vector register, and not a multiple of one: the remainder too
    X = np.vstack([rng.uniform(-np.pi, np.pi, (3, n)), rng.uniform(-5, 5, (3, n))])
    E = rng.uniform(-50, 50, (5, n))
    C = rng.uniform(0, 3, (3, n))
    k = core.arm_constants(arm.as_array()[:, None], 0)
    K = np.repeat(k[None, :], n, axis=0)  # every lane its own copy of the arm's constants
    P = np.empty((core.N_COEFFICIENTS, n))
    core.rigid_coefficients(K, P)
    out = np.empty((6, n))
    core.accelerations_lanes(P, X, E, C, out)
    for i in range(n):
        tau = E[:3, i] - C[:, i] * X[3:, i]
        want = core.joint_accelerations(k, *X[:, i], *tau, E[3, i], E[4, i])
        # Same operations in the same order: equal to rounding (1e-12 of the largest term).
        assert_allclose(out[3:, i], want, rtol=1e-12, atol=1e-12 * (1 + np.abs(want).max()))
        assert_allclose(out[:3, i], X[3:, i], rtol=0, atol=0)
