# Calibrating the paper's open choices to its Table 2 by search (issue 10): the rotor inertia of
# eq. 20 per joint, the position gain lambda, the size of the downward tip disturbance, how the
# impulse acts and whether the feedforward knows the payload. A candidate is judged on Table 2's
# four cases (K = 0, 0.1, 0.9, 1.9 at Ts = 5 ms, the sweep), by table2_distance: the mean
# |log10(ours / paper)| over Table 2's 20 numbers, the ratio column as impulse_ratio_paper
# (docs/paper-comparison.md). The grid of configs/paper-variants.yaml, 960 cases, gets 0.361
# at best by that measure (0.515 with the ratio as correction / (correction + feedforward)).
#   impulse-sweep optimize configs/paper-fit.yaml          # -> results/paper-fit/
#   impulse-sweep compare results/paper-fit --top 5       # the same distances, by compare
name: paper-fit
arm: yang3r
trajectory: {start: [1.0, -0.35, 0.0], end: [0.3, 0.6, 90.0], duration: 2.0, profile: quintic, elbow: up}
simulation: {sampling_time: 0.005, t_end: 2.0, max_step: 0.001}
payload: {force: 20.0, known: false}
disturbance: {time: 0.5, torque: [0.0, 0.0, 0.0], force: [0.0, -10.0]}
sweep:
  grid:
    damping.K: [0.0, 0.1, 0.9, 1.9]
optimize:
  variables:
    controller.rotor_inertia1: [0.25, 4.0]     # 0.25 to 4 times the link inertias (kg m^2)
    controller.rotor_inertia2: [0.15, 2.4]
    controller.rotor_inertia3: [0.025, 0.4]
    controller.position_gain: [0.0, 300.0]     # lambda (1/s); lambda Ts > 2 diverges
    disturbance.force2: [-40.0, 0.0]           # the step's downward tip force (N)
    controller.impulse_mode: {choice: [instant, hold]}
    payload.known: {choice: [false, true]}
  minimize: table2_distance
  budget: 105000                               # 250 generations of 105 candidates x 4 cases
  seed: 0
