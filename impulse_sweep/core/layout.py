"""Layout of the flat float arrays the kernels take and fill.

One case is one row of ``N_PARAMS`` floats; the config layer (``impulse_sweep.cases``) builds
the rows, the kernels read them by these indices. Angles are in radians, SI units throughout.
"""

# Arm (Table 1): link j = 0, 1, 2 at offset + j.
LENGTH = 0  # l_j (m)
CENTROID = 3  # r_j, centroid distance from the proximal joint (m)
MASS = 6  # m_j (kg)
INERTIA = 9  # I_j, centroidal inertia (kg m^2)
GRAVITY = 12  # g (m/s^2), along -y
# Desired motion (Section 2.4): tip pose (x, y, phi) from START to END over DURATION.
START = 13
END = 16
DURATION = 19
PROFILE = 20  # PROFILE_QUINTIC or PROFILE_CUBIC
ELBOW = 21  # +1.0 elbow up (q2 < 0), -1.0 elbow down (q2 > 0)
# Sampling and integration (Section 5 of the engine spec).
SAMPLING_TIME = 22  # Ts (s)
N_SAMPLES = 23  # N = t_end / Ts, a whole number
N_SUB = 24  # RK4 substeps per sampling interval
# Controller (eqs. 16, 20-22).
ROTOR_INERTIA = 25  # I_r per joint (kg m^2)
POSITION_GAIN = 28  # lambda (1/s)
IMPULSE_MODE = 29  # IMPULSE_INSTANT or IMPULSE_HOLD
# Plant (eq. 15-19).
DAMPING = 30  # C_i (N m s/rad)
PAYLOAD_FORCE = 33  # W (N), tip weight
PAYLOAD_KNOWN = 34  # 1.0 if the feedforward compensates W
DISTURBANCE_STEP = 35  # first global RK4 substep index at which the disturbance acts
DISTURBANCE_TORQUE = 36  # joint torques (N m)
DISTURBANCE_FORCE = 39  # tip force (fx, fy) (N)
N_PARAMS = 41

# The fields the desired motion depends on (Section 2.4; the link lengths through the IK).
PATH_FIELDS = (
    LENGTH, LENGTH + 1, LENGTH + 2, START, START + 1, START + 2, END, END + 1, END + 2,
    DURATION, PROFILE, ELBOW, SAMPLING_TIME,
)  # fmt: skip

PROFILE_QUINTIC = 0.0
PROFILE_CUBIC = 1.0
IMPULSE_INSTANT = 0.0
IMPULSE_HOLD = 1.0

METRIC_NAMES = (
    "peak_err_x", "peak_err_y", "peak_err_phi",
    "final_err_x", "final_err_y", "final_err_phi",
    "rms_err_x", "rms_err_y", "rms_err_phi",
    "correction_impulse1", "correction_impulse2", "correction_impulse3", "correction_impulse",
    "feedforward_impulse1", "feedforward_impulse2", "feedforward_impulse3", "feedforward_impulse",
    "total_impulse", "impulse_ratio",
)  # fmt: skip
N_METRICS = len(METRIC_NAMES)
PEAK_ERR = 0
FINAL_ERR = 3
RMS_ERR = 6
CORRECTION_IMPULSE = 9
FEEDFORWARD_IMPULSE = 13
TOTAL_IMPULSE = 17
IMPULSE_RATIO = 18

STATUS_OK = 0
STATUS_DIVERGED = 1
DIVERGENCE_RATE = 1e3  # rad/s: a joint rate above this counts as diverged

TRAJECTORY_COLUMNS = (
    "t", "x", "y", "phi", "x_des", "y_des", "phi_des",
    "q1", "q2", "q3", "q_des1", "q_des2", "q_des3",
    "qd1", "qd2", "qd3", "qd_des1", "qd_des2", "qd_des3",
    "tau_ff1", "tau_ff2", "tau_ff3", "impulse1", "impulse2", "impulse3",
)  # fmt: skip
N_TRAJECTORY_COLUMNS = len(TRAJECTORY_COLUMNS)
