# Flexible joints (issue 14, docs/drive.md): the scenario of configs/drive.yaml with the
# gears and rotors of its drive (n = 160, 100, 50; J_m = 5.55e-5, 3.35e-5, 1.75e-5 kg m^2)
# and a torsional spring at each joint (Spong's model), the same stiffness k at every joint
# from 1e2 to 1e6 N m/rad (null: rigid, the reference), damped across the spring with a
# damping ratio of 0.05, d_j = 2 (0.05) sqrt(k B_j), B = n^2 J_m. Harmonic Drive CSF gears of
# these sizes are about 3e3 (CSF-14) to 2.5e4 (CSF-25) N m/rad at low torque, typical values.
# The impulse law, instant (the impulse acts on the rotor, theta_dot += J / B) and hold, at
# the three sampling times: 14 x 2 x 3 = 84 cases; max_step 0.1 ms for the stiff springs.
#   impulse-sweep run configs/drive-flexible.yaml
#   impulse-sweep contour results/drive-flexible --x joint.stiffness1 --metric peak_err_x
# With the DC motors of configs/drive.yaml (hold only: a motor cannot deliver an instant):
#   impulse-sweep run configs/drive-flexible.yaml --out results/drive-flexible-dc \
#     --set drive.model=dc_motor --set 'sweep.grid.controller.impulse_mode=[hold]'
name: drive-flexible
arm: yang3r
trajectory: {start: [1.0, -0.35, 0.0], end: [0.3, 0.6, 90.0], duration: 2.0, profile: quintic, elbow: up}
simulation: {sampling_time: 0.005, t_end: 2.0, max_step: 0.0001}
controller: {position_gain: 0.0}
payload: {force: 20.0, known: false}
disturbance: {time: 0.5, force: [0.0, -10.0]}
drive:
  model: ideal
  gear_ratio: [160, 100, 50]
  rotor_inertia: [5.55e-5, 3.35e-5, 1.75e-5]   # eq. 20's I defaults to B = n^2 J_m
  friction: 1.0e-5
  torque_constant: 0.0603
  back_emf: 0.0603
  resistance: 1.16
  inductance: 0.00033
  voltage_limit: 48.0
sweep:
  grid:
    controller.impulse_mode: [instant, hold]
    simulation.sampling_time: [0.005, 0.01, 0.02]
  zip:
    joint.stiffness: [null, 100, 215.4, 464.2, 1000, 2154, 4642, 1e+04, 2.154e+04, 4.642e+04, 1e+05, 2.154e+05, 4.642e+05, 1e+06]
    joint.damping: [[0, 0, 0], [1.19, 0.579, 0.209], [1.75, 0.85, 0.307], [2.57, 1.25, 0.451], [3.77, 1.83, 0.661], [5.53, 2.69, 0.971], [8.12, 3.94, 1.43], [11.9, 5.79, 2.09], [17.5, 8.5, 3.07], [25.7, 12.5, 4.51], [37.7, 18.3, 6.61], [55.3, 26.9, 9.71], [81.2, 39.4, 14.3], [119, 57.9, 20.9]]
