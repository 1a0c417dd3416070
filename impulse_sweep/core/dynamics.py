"""Closed-form dynamics of the planar 3R arm (eqs. 1-19), in scalar form for the hot loop.

Derivation (docs/model.md): with absolute link angles a = L q (L lower-triangular ones), the
centroid of link k is p_k = sum_i rho_ki (cos a_i, sin a_i), rho_ki = l_i (i < k), r_k (i = k).
The kinetic energy (eq. 2-4) is 1/2 ad^T D(a) ad with

    D_ij = beta_ij cos(a_i - a_j) + delta_ij I_i,    beta_ij = sum_k m_k rho_ki rho_kj,

Lagrange's equation (eq. 1) gives D ad' + c = Q_abs, with the inertia power terms (eq. 10-13)

    c_i = sum_j beta_ij sin(a_i - a_j) ad_j^2,

gravity G_i = g gamma_i cos a_i (gamma_i = sum_k m_k rho_ki), and a tip force F contributing
l_i (-sin a_i Fx + cos a_i Fy). Joint-space terms follow from ad = L qd: M = L^T D L,
h = L^T c, g(q) = L^T G, and joint torques enter as Q_abs = L^-T tau (tau_i - tau_{i+1}).
"""

import numpy as np

from .jit import jit
from .layout import CENTROID, GRAVITY, INERTIA, LENGTH, MASS
from .trig import sincos

# Indices into the per-case constants array built by `arm_constants`.
B11, B12, B13, B22, B23, B33, G1, G2, G3, I1, I2, I3, GRAV, L1, L2, L3 = range(16)
N_CONSTANTS = 16


@jit
def arm_constants(arm, i):
    """Mass-distribution constants (beta, gamma, I, g, l) of lane i of an arm block."""
    l1, l2, l3 = arm[LENGTH, i], arm[LENGTH + 1, i], arm[LENGTH + 2, i]
    r1, r2, r3 = arm[CENTROID, i], arm[CENTROID + 1, i], arm[CENTROID + 2, i]
    m1, m2, m3 = arm[MASS, i], arm[MASS + 1, i], arm[MASS + 2, i]
    k = np.empty(N_CONSTANTS)
    k[B11] = m1 * r1 * r1 + (m2 + m3) * l1 * l1
    k[B12] = (m2 * r2 + m3 * l2) * l1
    k[B13] = m3 * r3 * l1
    k[B22] = m2 * r2 * r2 + m3 * l2 * l2
    k[B23] = m3 * r3 * l2
    k[B33] = m3 * r3 * r3
    k[G1] = m1 * r1 + (m2 + m3) * l1
    k[G2] = m2 * r2 + m3 * l2
    k[G3] = m3 * r3
    k[I1], k[I2], k[I3] = arm[INERTIA, i], arm[INERTIA + 1, i], arm[INERTIA + 2, i]
    k[GRAV] = arm[GRAVITY, i]
    k[L1], k[L2], k[L3] = l1, l2, l3
    return k


@jit
def arm_constants_lanes(arm, out):
    """out (n, N_CONSTANTS): the constants of every lane of an arm block (ARM_FIELDS, n).

    Lane-major, so that a lane's constants are one contiguous row for the scalar kernels.
    """
    for i in range(arm.shape[1]):
        k = arm_constants(arm, i)
        for c in range(N_CONSTANTS):  # element by element: no shape-check code to compile
            out[i, c] = k[c]


@jit
def link_trig(q1, q2, q3):
    """cos and sin of the absolute link angles a_1, a_2, a_3, shared by every term."""
    a2 = q1 + q2
    s1, c1 = sincos(q1)
    s2, c2 = sincos(a2)
    s3, c3 = sincos(a2 + q3)
    return c1, s1, c2, s2, c3, s3


@jit
def absolute_inertia(k, c1, s1, c2, s2, c3, s3):
    """Upper triangle (d11, d12, d13, d22, d23, d33) of D(a) and the sines sin(a_i - a_j)."""
    s12 = s1 * c2 - c1 * s2
    s13 = s1 * c3 - c1 * s3
    s23 = s2 * c3 - c2 * s3
    d12 = k[B12] * (c1 * c2 + s1 * s2)
    d13 = k[B13] * (c1 * c3 + s1 * s3)
    d23 = k[B23] * (c2 * c3 + s2 * s3)
    return (k[B11] + k[I1], d12, d13, k[B22] + k[I2], d23, k[B33] + k[I3]), (s12, s13, s23)


@jit
def absolute_bias(k, sines, ad1, ad2, ad3):
    """Inertia power terms c(a, ad) in absolute coordinates (eqs. 10-13)."""
    s12, s13, s23 = sines
    w1, w2, w3 = ad1 * ad1, ad2 * ad2, ad3 * ad3
    b12, b13, b23 = k[B12] * s12, k[B13] * s13, k[B23] * s23
    return b12 * w2 + b13 * w3, -b12 * w1 + b23 * w3, -b13 * w1 - b23 * w2


@jit
def absolute_load(k, c1, s1, c2, s2, c3, s3, fx, fy):
    """Generalized forces of gravity (sign: as a load, Q = -dV/da) and a tip force (eq. 14)."""
    g = k[GRAV]
    return (
        k[L1] * (fy * c1 - fx * s1) - g * k[G1] * c1,
        k[L2] * (fy * c2 - fx * s2) - g * k[G2] * c2,
        k[L3] * (fy * c3 - fx * s3) - g * k[G3] * c3,
    )


@jit
def solve_symmetric(d, r1, r2, r3):
    """x = D^-1 r for a symmetric 3x3 D = (d11, d12, d13, d22, d23, d33), by cofactors."""
    a, b, c, e, f, i = d
    A11 = e * i - f * f
    A12 = c * f - b * i
    A13 = b * f - c * e
    A22 = a * i - c * c
    A23 = b * c - a * f
    A33 = a * e - b * b
    inv_det = 1.0 / (a * A11 + b * A12 + c * A13)
    return (
        (A11 * r1 + A12 * r2 + A13 * r3) * inv_det,
        (A12 * r1 + A22 * r2 + A23 * r3) * inv_det,
        (A13 * r1 + A23 * r2 + A33 * r3) * inv_det,
    )


@jit
def joint_accelerations(k, q1, q2, q3, qd1, qd2, qd3, tau1, tau2, tau3, fx, fy):
    """qdd of eq. 19 under joint torques tau and a tip force (fx, fy), in one pass."""
    c1, s1, c2, s2, c3, s3 = link_trig(q1, q2, q3)
    d, sines = absolute_inertia(k, c1, s1, c2, s2, c3, s3)
    ad2 = qd1 + qd2
    cb1, cb2, cb3 = absolute_bias(k, sines, qd1, ad2, ad2 + qd3)
    ql1, ql2, ql3 = absolute_load(k, c1, s1, c2, s2, c3, s3, fx, fy)
    add1, add2, add3 = solve_symmetric(
        d, tau1 - tau2 + ql1 - cb1, tau2 - tau3 + ql2 - cb2, tau3 + ql3 - cb3
    )
    return add1, add2 - add1, add3 - add2


@jit
def inverse_dynamics(k, q1, q2, q3, qd1, qd2, qd3, qdd1, qdd2, qdd3, fx, fy):
    """Joint torques tau = M qdd + h + g - J^T [fx, fy, 0] (eq. 16 without damping)."""
    c1, s1, c2, s2, c3, s3 = link_trig(q1, q2, q3)
    d, sines = absolute_inertia(k, c1, s1, c2, s2, c3, s3)
    d11, d12, d13, d22, d23, d33 = d
    ad2 = qd1 + qd2
    cb1, cb2, cb3 = absolute_bias(k, sines, qd1, ad2, ad2 + qd3)
    ql1, ql2, ql3 = absolute_load(k, c1, s1, c2, s2, c3, s3, fx, fy)
    add1 = qdd1
    add2 = add1 + qdd2
    add3 = add2 + qdd3
    Q1 = d11 * add1 + d12 * add2 + d13 * add3 + cb1 - ql1
    Q2 = d12 * add1 + d22 * add2 + d23 * add3 + cb2 - ql2
    Q3 = d13 * add1 + d23 * add2 + d33 * add3 + cb3 - ql3
    return Q1 + Q2 + Q3, Q2 + Q3, Q3  # L^T Q


@jit
def geared_impulse_response(k, rotor1, rotor2, rotor3, q1, q2, q3, j1, j2, j3):
    """Joint-rate jump (M(q) + diag(B))^-1 J of rigid joints with rotors B (docs/model.md 10).

    In absolute coordinates diag(B) adds L^-T diag(B) L^-1: B1 + B2, B2 + B3, B3 on D's
    diagonal and -B2, -B3 beside it.
    """
    c1, s1, c2, s2, c3, s3 = link_trig(q1, q2, q3)
    (d11, d12, d13, d22, d23, d33), _ = absolute_inertia(k, c1, s1, c2, s2, c3, s3)
    d = (d11 + rotor1 + rotor2, d12 - rotor2, d13, d22 + rotor2 + rotor3, d23 - rotor3,
         d33 + rotor3)  # fmt: skip
    a1, a2, a3 = solve_symmetric(d, j1 - j2, j2 - j3, j3)
    return a1, a2 - a1, a3 - a2


@jit
def mass_matrix_into(k, q, out):
    """Fill out (3, 3) with M(q) = L^T D L (eq. 5)."""
    c1, s1, c2, s2, c3, s3 = link_trig(q[0], q[1], q[2])
    (d11, d12, d13, d22, d23, d33), _ = absolute_inertia(k, c1, s1, c2, s2, c3, s3)
    out[2, 2] = d33
    out[1, 2] = out[2, 1] = d23 + d33
    out[1, 1] = d22 + 2.0 * d23 + d33
    out[0, 2] = out[2, 0] = d13 + d23 + d33
    out[0, 1] = out[1, 0] = d12 + d13 + d22 + 2.0 * d23 + d33
    out[0, 0] = d11 + d22 + d33 + 2.0 * (d12 + d13 + d23)


@jit
def energy(k, q1, q2, q3, qd1, qd2, qd3):
    """Kinetic plus gravitational potential energy (J), for conservation checks."""
    c1, s1, c2, s2, c3, s3 = link_trig(q1, q2, q3)
    d, _ = absolute_inertia(k, c1, s1, c2, s2, c3, s3)
    d11, d12, d13, d22, d23, d33 = d
    ad1 = qd1
    ad2 = ad1 + qd2
    ad3 = ad2 + qd3
    kinetic = 0.5 * (d11 * ad1 * ad1 + d22 * ad2 * ad2 + d33 * ad3 * ad3) + (
        d12 * ad1 * ad2 + d13 * ad1 * ad3 + d23 * ad2 * ad3
    )
    potential = k[GRAV] * (k[G1] * s1 + k[G2] * s2 + k[G3] * s3)
    return kinetic + potential


# Per-lane coefficients of the rigid plant's right-hand side (`rigid_coefficients`).
D11, D22, D33, C12, C13, C23, W1, W2, W3, R1, R2, R3 = range(12)
N_COEFFICIENTS = 12


@jit
def rigid_coefficients(K, out):
    """out (N_COEFFICIENTS, n): what `accelerations_lanes` reads of each lane's arm.

    K (n, N_CONSTANTS) holds the arm constants per lane (`arm_constants_lanes`): D's
    diagonal, the beta couplings, g gamma_i and the lengths, computed once per block rather
    than in every stage, field-major so that the vectorized loop reads them lane by lane.
    """
    for i in range(K.shape[0]):
        out[D11, i], out[D22, i], out[D33, i] = (
            K[i, B11] + K[i, I1],
            K[i, B22] + K[i, I2],
            K[i, B33] + K[i, I3],
        )
        out[C12, i], out[C13, i], out[C23, i] = K[i, B12], K[i, B13], K[i, B23]
        out[W1, i], out[W2, i], out[W3, i] = (
            K[i, GRAV] * K[i, G1],
            K[i, GRAV] * K[i, G2],
            K[i, GRAV] * K[i, G3],
        )
        out[R1, i], out[R2, i], out[R3, i] = K[i, L1], K[i, L2], K[i, L3]


@jit
def accelerations_lanes(P, X, E, C, out):
    """d/dt of many states: the damped rigid plant of eq. 19, vectorized across lanes.

    P (N_COEFFICIENTS, n): each lane's arm (`rigid_coefficients`); X (6, n): q1..3, qd1..3
    per lane; E (5, n): joint torques and tip force (fx, fy); C (3, n): joint damping;
    out (6, n): qd and qdd. The formulas of `joint_accelerations` and its helpers, written out
    in the loop body: LLVM inlines only small calls (`sincos`, `solve_symmetric`) there, and a
    loop with a call left in it, or tuples of tuples, is not vectorized. The loop writes only
    qdd: LLVM checks at run time that no written row overlaps a read one, and gives up
    ("too many memory checks") past about a hundred row pairs, so qd is copied in a loop of
    its own. The tests hold the two forms equal and check that the loop has a vector body.
    """
    n = X.shape[1]
    for i in range(n):
        d11, d22, d33 = P[D11, i], P[D22, i], P[D33, i]
        b12, b13, b23 = P[C12, i], P[C13, i], P[C23, i]
        g1, g2, g3 = P[W1, i], P[W2, i], P[W3, i]
        l1, l2, l3 = P[R1, i], P[R2, i], P[R3, i]
        a2 = X[0, i] + X[1, i]
        s1, c1 = sincos(X[0, i])
        s2, c2 = sincos(a2)
        s3, c3 = sincos(a2 + X[2, i])
        qd1, qd2, qd3 = X[3, i], X[4, i], X[5, i]
        tau1 = E[0, i] - C[0, i] * qd1
        tau2 = E[1, i] - C[1, i] * qd2
        tau3 = E[2, i] - C[2, i] * qd3
        fx, fy = E[3, i], E[4, i]
        # D(a) and c(a, ad) of the module docstring; sin(a_i - a_j) by the product formula.
        d12 = b12 * (c1 * c2 + s1 * s2)
        d13 = b13 * (c1 * c3 + s1 * s3)
        d23 = b23 * (c2 * c3 + s2 * s3)
        p12 = b12 * (s1 * c2 - c1 * s2)
        p13 = b13 * (s1 * c3 - c1 * s3)
        p23 = b23 * (s2 * c3 - c2 * s3)
        ad2 = qd1 + qd2
        ad3 = ad2 + qd3
        w1, w2, w3 = qd1 * qd1, ad2 * ad2, ad3 * ad3
        r1 = tau1 - tau2 + l1 * (fy * c1 - fx * s1) - g1 * c1 - (p12 * w2 + p13 * w3)
        r2 = tau2 - tau3 + l2 * (fy * c2 - fx * s2) - g2 * c2 - (-p12 * w1 + p23 * w3)
        r3 = tau3 + l3 * (fy * c3 - fx * s3) - g3 * c3 - (-p13 * w1 - p23 * w2)
        add1, add2, add3 = solve_symmetric((d11, d12, d13, d22, d23, d33), r1, r2, r3)
        out[3, i], out[4, i], out[5, i] = add1, add2 - add1, add3 - add2
    for j in range(3):
        for i in range(n):
            out[j, i] = X[3 + j, i]
