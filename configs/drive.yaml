# The paper's future work (issue 14, docs/drive.md): the scenario of configs/paper.yaml (an
# unknown 20 N payload, a 10 N downward tip step at 0.5 s, K = 0 .. 1.9 x Ts = 5, 10, 20 ms)
# with and without a realistic drive at each joint: a maxon RE 40 (148877, 48 V) behind a
# Harmonic Drive CSF gear, n = 160, 100, 50. Motor values as the maxon catalogue lists them
# (R = 1.16 ohm, L = 0.33 mH, k_t = 60.3 mN m/A, k_b = k_t in SI, rotor 142 g cm^2); the
# wave generators' inertia (CSF-25, -20, -14) added to the rotor's; the viscous friction is a
# typical value from the no-load current, not a datasheet figure. The four setups (zip):
#   paper     ideal drive, no rotor, eq. 20's I = the link inertias, instant (configs/paper.yaml)
#   geared    ideal drive with the gears and rotors: (M + diag(B)) qdd, I = B, instant
#   geared    the same, hold (the impulse spread over Ts), to tell the mode from the motor
#   dc_motor  the DC motors commanded by voltage (|V| <= 48 V), I = B, hold
# 4 setups x 20 K x 3 Ts = 240 cases. max_step 0.5 ms: L / R = 0.28 ms needs at most 0.71 ms.
#   impulse-sweep run configs/drive.yaml
#   impulse-sweep contour results/drive --metric correction_impulse --where drive.model=dc_motor
name: drive
arm: yang3r
trajectory: {start: [1.0, -0.35, 0.0], end: [0.3, 0.6, 90.0], duration: 2.0, profile: quintic, elbow: up}
simulation: {sampling_time: 0.005, t_end: 2.0, max_step: 0.0005}
controller: {position_gain: 0.0}
damping: {K: 0.0}
payload: {force: 20.0, known: false}
disturbance: {time: 0.5, force: [0.0, -10.0]}
drive:
  torque_constant: 0.0603        # N m/A
  back_emf: 0.0603               # V s/rad (= k_t in SI units)
  resistance: 1.16               # ohm
  inductance: 0.00033            # H
  voltage_limit: 48.0            # V
sweep:
  grid:
    damping.K: {linspace: [0.0, 1.9, 20]}
    simulation.sampling_time: [0.005, 0.01, 0.02]
  zip:
    drive.model: [ideal, ideal, ideal, dc_motor]
    drive.gear_ratio: [[1, 1, 1], [160, 100, 50], [160, 100, 50], [160, 100, 50]]
    # J_m = rotor 1.42e-5 + wave generator 4.13e-5 (CSF-25), 1.93e-5 (CSF-20), 0.33e-5 (CSF-14)
    drive.rotor_inertia: [[0, 0, 0], [5.55e-5, 3.35e-5, 1.75e-5], [5.55e-5, 3.35e-5, 1.75e-5], [5.55e-5, 3.35e-5, 1.75e-5]]
    drive.friction: [[0, 0, 0], [1.0e-5, 1.0e-5, 1.0e-5], [1.0e-5, 1.0e-5, 1.0e-5], [1.0e-5, 1.0e-5, 1.0e-5]]
    # eq. 20's I: the link inertias for the paper, B = n^2 J_m with the drive
    controller.rotor_inertia: [[1.0, 0.6, 0.1], [1.4208, 0.335, 0.04375], [1.4208, 0.335, 0.04375], [1.4208, 0.335, 0.04375]]
    controller.impulse_mode: [instant, instant, hold, hold]
