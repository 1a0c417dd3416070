"""Tip kinematics and the desired motion (issue 2, sections 1, 2 and 8).

Forward kinematics against a hand-written sum and the reference, the Jacobian against central
differences of forward kinematics, IK(FK(q)) = q on both elbow branches, and the desired joint
motion (eqs. 23-25) against time differences of IK along the straight-line path.
"""

import naive
import numpy as np
import pytest
from conftest import arms, joint_angles
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from numpy.testing import assert_allclose

from impulse_sweep.arm import YANG3R
from impulse_sweep.core import layout as L
from impulse_sweep.core.kinematics import desired_state, time_scaling
from impulse_sweep.kinematics import forward_kinematics, inverse_kinematics, jacobian


def wrapped(angle):
    """Angle difference folded into [-pi, pi)."""
    return (np.asarray(angle) + np.pi) % (2 * np.pi) - np.pi


def reach(arm):
    return sum(arm.length)


# ---------------------------------------------------------------- forward kinematics


@settings(deadline=None, max_examples=100)
@given(q=joint_angles, arm=arms)
def test_forward_kinematics_matches_hand_sum_and_reference(q, arm):
    a = np.cumsum(q)
    ln = np.asarray(arm.length)
    expected = np.array([ln @ np.cos(a), ln @ np.sin(a), a[2]])
    # Three-term sums of O(reach) values: rounding only, 1e-13 of the reach.
    assert_allclose(forward_kinematics(q, arm), expected, rtol=1e-13, atol=1e-13 * reach(arm))
    assert_allclose(
        forward_kinematics(q, arm),
        naive.forward_kinematics(q, arm),
        rtol=1e-13,
        atol=1e-13 * reach(arm),
    )


@settings(deadline=None, max_examples=100)
@given(q=st.tuples(*[st.floats(-1e4, 1e4)] * 3).map(np.array), arm=arms)
def test_forward_kinematics_at_large_angles(q, arm):
    """Angles far outside [-pi, pi] (a spinning joint before divergence is declared)."""
    a = np.cumsum(q)
    ln = np.asarray(arm.length)
    # Both sides evaluate sin/cos of the same doubles a_j; a faithful range reduction leaves
    # ~1e-16 absolute error per term, so 1e-13 of the reach.
    assert_allclose(
        forward_kinematics(q, arm)[:2],
        [ln @ np.cos(a), ln @ np.sin(a)],
        rtol=0,
        atol=1e-13 * reach(arm),
    )


def test_forward_kinematics_stretched_and_folded():
    l1, l2, l3 = YANG3R.length
    # Exact sums of the link lengths (cos 0 = 1): rounding only.
    assert_allclose(forward_kinematics([0.0, 0.0, 0.0]), [l1 + l2 + l3, 0, 0], rtol=1e-15, atol=0)
    # Straight up, then the forearm folded back down and the hand pointing right; sin/cos of
    # pi/2 and pi carry ~1e-16 rounding, hence atol 1e-15 m.
    assert_allclose(
        forward_kinematics([np.pi / 2, np.pi, np.pi / 2]),
        [l3, l1 - l2, 2 * np.pi],
        rtol=0,
        atol=1e-15,
    )


# ---------------------------------------------------------------- Jacobian


@settings(deadline=None, max_examples=100)
@given(q=joint_angles, arm=arms)
def test_jacobian_matches_central_differences(q, arm):
    step = 1e-4
    fd = np.empty((3, 3))
    for k in range(3):
        e = np.zeros(3)
        e[k] = step
        fd[:, k] = (forward_kinematics(q + e, arm) - forward_kinematics(q - e, arm)) / (2 * step)
    # Central difference: truncation step^2 / 6 * reach ~ 2e-9 reach, rounding eps * reach /
    # step ~ 2e-12 reach; 1e-8 of the reach covers both with margin.
    assert_allclose(jacobian(q, arm), fd, rtol=1e-8, atol=1e-8 * reach(arm))
    # The phi row is exactly (1, 1, 1).
    assert np.array_equal(jacobian(q, arm)[2], np.ones(3))
    # And the reference's influence-coefficient Jacobian agrees to rounding.
    assert_allclose(jacobian(q, arm), naive.jacobian(q, arm), rtol=1e-13, atol=1e-13 * reach(arm))


@settings(deadline=None, max_examples=100)
@given(q=joint_angles, arm=arms)
def test_jacobian_determinant_is_l1_l2_sin_q2(q, arm):
    l1, l2, _ = arm.length
    # A 3x3 determinant of O(reach) entries: rounding ~1e-15 reach^2.
    assert_allclose(
        np.linalg.det(jacobian(q, arm)),
        l1 * l2 * np.sin(q[1]),
        rtol=1e-10,
        atol=1e-12 * reach(arm) ** 2,
    )


# ---------------------------------------------------------------- inverse kinematics

MIN_SIN_Q2 = 0.05  # keep the elbow well away from the singular set (|sin q2| < 1e-6)


@settings(deadline=None, max_examples=200)
@given(q=joint_angles, arm=arms)
def test_inverse_kinematics_recovers_q_on_its_branch(q, arm):
    assume(abs(np.sin(q[1])) >= MIN_SIN_Q2)
    # q2 with sin q2 < 0 is the elbow-up branch, sin q2 > 0 elbow-down (spec section 2).
    elbow = "up" if np.sin(q[1]) < 0 else "down"
    pose = forward_kinematics(q, arm)
    got = inverse_kinematics(*pose, arm=arm, elbow=elbow)
    # IK is conditioned by 1/|sin q2| <= 20 here: rounding of O(1) inputs gives ~1e-14 rad;
    # 1e-9 rad is a loose but meaningful bound (a wrong branch is off by O(1)).
    assert_allclose(wrapped(got - q), np.zeros(3), rtol=0, atol=1e-9)
    # Sign of q2 per branch, with the principal q2 in (-pi, pi).
    assert (got[1] < 0) if elbow == "up" else (got[1] > 0)
    assert -np.pi < got[1] < np.pi


@settings(deadline=None, max_examples=200)
@given(q=joint_angles, arm=arms)
def test_inverse_kinematics_other_branch_reaches_the_same_pose(q, arm):
    assume(abs(np.sin(q[1])) >= MIN_SIN_Q2)
    pose = forward_kinematics(q, arm)
    for elbow, sign in (("up", -1.0), ("down", 1.0)):
        got = inverse_kinematics(*pose, arm=arm, elbow=elbow)
        assert np.sign(got[1]) == sign
        # Mirror branches share cos q2 (same wrist distance).
        assert_allclose(np.cos(got[1]), np.cos(q[1]), rtol=0, atol=1e-12)
        # FK(IK(pose)) = pose; angle conditioning as above, lengths scale the position error.
        reached = forward_kinematics(got, arm)
        assert_allclose(reached[:2], pose[:2], rtol=0, atol=1e-12 * reach(arm))
        assert_allclose(wrapped(reached[2] - pose[2]), 0.0, rtol=0, atol=1e-12)


def test_inverse_kinematics_matches_reference_on_the_paper_path():
    for pose in ((1.0, -0.35, 0.0), (0.3, 0.6, np.pi / 2), (0.65, 0.125, np.pi / 4)):
        for elbow, sign in (("up", 1.0), ("down", -1.0)):
            # Same closed form: rounding only.
            assert_allclose(
                inverse_kinematics(*pose, elbow=elbow),
                naive.inverse_kinematics(*pose, YANG3R, sign),
                rtol=1e-13,
                atol=1e-13,
            )


def test_inverse_kinematics_rejects_unreachable_and_singular_poses():
    l1, l2, l3 = YANG3R.length
    with pytest.raises(ValueError):
        inverse_kinematics(2.0, 0.0, 0.0)  # beyond full reach (1.25 m)
    with pytest.raises(ValueError):
        # Wrist at the base: inside the hole of radius l1 - l2 = 0.1 m.
        inverse_kinematics(l3, 0.0, 0.0)
    with pytest.raises(ValueError):
        # Fully stretched: on the workspace boundary, sin q2 = 0.
        inverse_kinematics(l1 + l2 + l3, 0.0, 0.0, elbow="down")
    with pytest.raises(ValueError):
        inverse_kinematics(float("nan"), 0.0, 0.0)
    with pytest.raises(ValueError):
        inverse_kinematics(1.0, -0.35, 0.0, elbow="sideways")


def test_inverse_kinematics_singularity_threshold():
    """|sin q2| just above 1e-6 is accepted, just below is rejected (spec section 2)."""
    for sin_q2, ok in ((3e-6, True), (3e-7, False)):
        q = np.array([0.2, -np.arcsin(sin_q2), 0.1])
        pose = forward_kinematics(q)
        if ok:
            inverse_kinematics(*pose, elbow="up")
        else:
            with pytest.raises(ValueError):
                inverse_kinematics(*pose, elbow="up")


# ---------------------------------------------------------------- desired motion (eqs. 23-25)


def profile_s(tau, profile):
    """s(tau) of the spec, written from section 2."""
    if profile == L.PROFILE_CUBIC:
        return 3 * tau**2 - 2 * tau**3
    return 10 * tau**3 - 15 * tau**4 + 6 * tau**5


@pytest.mark.parametrize("profile", [L.PROFILE_QUINTIC, L.PROFILE_CUBIC])
def test_time_scaling_boundary_values(profile):
    T = 2.0
    # Exact polynomial values at the ends: s = 0 and 1; rates 0 (the cubic's acceleration is +-6).
    s0 = time_scaling(profile, 0.0, T)
    s1 = time_scaling(profile, T * (1 - 1e-12), T)
    assert_allclose(s0[:2], [0.0, 0.0], rtol=0, atol=1e-15)
    assert_allclose(s1[:2], [1.0, 0.0], rtol=0, atol=1e-10)  # tau = 1 - 1e-12, s' ~ 1e-11
    # Held at the end for t >= T.
    assert time_scaling(profile, T, T) == (1.0, 0.0, 0.0)
    assert time_scaling(profile, 5 * T, T) == (1.0, 0.0, 0.0)
    for tau in (0.1, 0.37, 0.5, 0.9):
        # Horner form vs power form: rounding only.
        assert_allclose(
            time_scaling(profile, tau * T, T)[0], profile_s(tau, profile), rtol=1e-14, atol=1e-15
        )


def path_blocks(profile, elbow):
    """The paper's path as one-lane blocks, with its task fields as (start, end, T)."""
    b = naive.blocks_of([naive.make_case(profile=profile, elbow=elbow)])
    task = b.task[:, 0]
    return b, task[L.START : L.START + 3], task[L.END : L.END + 3], task[L.DURATION]


@settings(deadline=None, max_examples=60)
@given(
    frac=st.floats(0.01, 0.99),
    profile=st.sampled_from([L.PROFILE_QUINTIC, L.PROFILE_CUBIC]),
    elbow=st.sampled_from([1.0, -1.0]),
)
def test_desired_motion_is_the_time_derivative_of_ik(frac, profile, elbow):
    """qd_d = J^-1 V (eq. 24) and qdd_d = J^-1 (A - Jdot qd_d) (eq. 25) are d/dt of IK(pose(t))."""
    b, start, end, T = path_blocks(profile, elbow)
    name = "up" if elbow == 1.0 else "down"

    def q_of(t):
        return inverse_kinematics(*(start + (end - start) * profile_s(t / T, profile)), elbow=name)

    t = frac * T
    out = np.empty(12)
    assert desired_state(b.task, b.model, 0, t, out)
    # Pose on the straight line and q by IK: same formulas, rounding only.
    assert_allclose(
        out[:3], start + (end - start) * profile_s(t / T, profile), rtol=1e-13, atol=1e-13
    )
    assert_allclose(out[3:6], q_of(t), rtol=1e-12, atol=1e-12)
    dt = 1e-3
    qs = [q_of(t + i * dt) for i in (-2, -1, 0, 1, 2)]
    qd_fd = (-qs[4] + 8 * qs[3] - 8 * qs[1] + qs[0]) / (12 * dt)
    qdd_fd = (-qs[4] + 16 * qs[3] - 30 * qs[2] + 16 * qs[1] - qs[0]) / (12 * dt**2)
    # 5-point stencils at dt = 1e-3 s on a 2 s motion: truncation ~ dt^4 |q^(5)| ~ 1e-10;
    # rounding ~ eps / dt ~ 1e-13 (rate) and eps / dt^2 ~ 1e-10 (acceleration). Scales: |qd|
    # up to ~3 rad/s, |qdd| up to ~10 rad/s^2, so 1e-7 absolute is a tight but safe bound.
    assert_allclose(out[6:9], qd_fd, rtol=1e-7, atol=1e-7)
    assert_allclose(out[9:12], qdd_fd, rtol=1e-6, atol=1e-6)
    assert (out[4] < 0) if elbow == 1.0 else (out[4] > 0)


def test_desired_motion_holds_at_the_end_pose():
    b, _, end, T = path_blocks(L.PROFILE_QUINTIC, 1.0)
    for t in (T, T + 0.37):
        out = np.empty(12)
        assert desired_state(b.task, b.model, 0, t, out)
        # start + (end - start) * 1 may differ from end by one rounding: 1e-15 absolute.
        assert_allclose(out[:3], end, rtol=0, atol=1e-15)
        assert_allclose(out[3:6], inverse_kinematics(*end), rtol=0, atol=1e-13)
        assert np.array_equal(out[6:12], np.zeros(6))  # rates and accelerations exactly zero
