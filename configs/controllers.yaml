# The impulse law beside the laws the paper argues against (issue 11, docs/controllers.md):
# the paper's scenario (an unknown 20 N payload, a 10 N downward tip step at 0.5 s) at its
# three sampling times, each law over a range of its own gains. The zip lists one (law, gains)
# row per line of each axis; a law ignores the other laws' gains (they are recorded).
#   feedforward      eq. 16 alone
#   impulse          rotor inertia I_r = (0.25, 0.5, 1, 2) x the link inertias, lambda = 0, 10, 30 1/s
#   pid              kp = (100, 300, 1000, 3000) x I, kd = (10, 30, 100) x I (N m/rad, N m s/rad)
#   computed_torque  omega = 5, 10, 20, 40, 80 1/s, zeta = 1
# 30 laws and gains x 3 sampling times = 90 cases.
#   impulse-sweep run configs/controllers.yaml
#   impulse-sweep pareto results/controllers --minimize peak_err_x --minimize correction_impulse --by law
name: controllers
arm: yang3r
trajectory: {start: [1.0, -0.35, 0.0], end: [0.3, 0.6, 90.0], duration: 2.0}
simulation: {sampling_time: 0.005, t_end: 2.0, max_step: 0.001}
payload: {force: 20.0, known: false}
disturbance: {time: 0.5, force: [0.0, -10.0]}
sweep:
  grid:
    simulation.sampling_time: [0.005, 0.01, 0.02]
  zip:
    controller.law: [feedforward, impulse, impulse, impulse, impulse, impulse, impulse, impulse, impulse, impulse, impulse, impulse, impulse, pid, pid, pid, pid, pid, pid, pid, pid, pid, pid, pid, pid, computed_torque, computed_torque, computed_torque, computed_torque, computed_torque]
    controller.rotor_inertia: [[1, 0.6, 0.1], [0.25, 0.15, 0.025], [0.25, 0.15, 0.025], [0.25, 0.15, 0.025], [0.5, 0.3, 0.05], [0.5, 0.3, 0.05], [0.5, 0.3, 0.05], [1, 0.6, 0.1], [1, 0.6, 0.1], [1, 0.6, 0.1], [2, 1.2, 0.2], [2, 1.2, 0.2], [2, 1.2, 0.2], [1, 0.6, 0.1], [1, 0.6, 0.1], [1, 0.6, 0.1], [1, 0.6, 0.1], [1, 0.6, 0.1], [1, 0.6, 0.1], [1, 0.6, 0.1], [1, 0.6, 0.1], [1, 0.6, 0.1], [1, 0.6, 0.1], [1, 0.6, 0.1], [1, 0.6, 0.1], [1, 0.6, 0.1], [1, 0.6, 0.1], [1, 0.6, 0.1], [1, 0.6, 0.1], [1, 0.6, 0.1]]
    controller.position_gain: [0, 0, 10, 30, 0, 10, 30, 0, 10, 30, 0, 10, 30, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0]
    controller.kp: [[1, 0.6, 0.1], [1, 0.6, 0.1], [1, 0.6, 0.1], [1, 0.6, 0.1], [1, 0.6, 0.1], [1, 0.6, 0.1], [1, 0.6, 0.1], [1, 0.6, 0.1], [1, 0.6, 0.1], [1, 0.6, 0.1], [1, 0.6, 0.1], [1, 0.6, 0.1], [1, 0.6, 0.1], [100, 60, 10], [100, 60, 10], [100, 60, 10], [300, 180, 30], [300, 180, 30], [300, 180, 30], [1000, 600, 100], [1000, 600, 100], [1000, 600, 100], [3000, 1800, 300], [3000, 1800, 300], [3000, 1800, 300], [1, 0.6, 0.1], [1, 0.6, 0.1], [1, 0.6, 0.1], [1, 0.6, 0.1], [1, 0.6, 0.1]]
    controller.kd: [[1, 0.6, 0.1], [1, 0.6, 0.1], [1, 0.6, 0.1], [1, 0.6, 0.1], [1, 0.6, 0.1], [1, 0.6, 0.1], [1, 0.6, 0.1], [1, 0.6, 0.1], [1, 0.6, 0.1], [1, 0.6, 0.1], [1, 0.6, 0.1], [1, 0.6, 0.1], [1, 0.6, 0.1], [10, 6, 1], [30, 18, 3], [100, 60, 10], [10, 6, 1], [30, 18, 3], [100, 60, 10], [10, 6, 1], [30, 18, 3], [100, 60, 10], [10, 6, 1], [30, 18, 3], [100, 60, 10], [1, 0.6, 0.1], [1, 0.6, 0.1], [1, 0.6, 0.1], [1, 0.6, 0.1], [1, 0.6, 0.1]]
    controller.omega: [1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 5, 10, 20, 40, 80]
