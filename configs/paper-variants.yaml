# What the paper leaves open, swept: is the payload known to the feedforward, how the impulse
# acts, the rotor inertia of eq. 20 (as a multiple of the link inertias), the step disturbance,
# and a position term in the impulse law; each variant at Table 2's four damping values.
# `impulse-sweep compare results/paper-variants` ranks the variants against Table 2.
name: paper-variants
arm: yang3r
trajectory: {start: [1.0, -0.35, 0.0], end: [0.3, 0.6, 90.0], duration: 2.0}
simulation: {sampling_time: 0.005, t_end: 2.0, max_step: 0.001}
payload: {force: 20.0, known: false}
disturbance: {time: 0.5}
sweep:
  grid:
    payload.known: [false, true]
    controller.impulse_mode: [instant, hold]
    controller.rotor_inertia:
      - [0.25, 0.15, 0.025]
      - [0.5, 0.3, 0.05]
      - [1.0, 0.6, 0.1]
      - [2.0, 1.2, 0.2]
      - [4.0, 2.4, 0.4]
    controller.position_gain: [0.0, 10.0, 30.0, 100.0]
    disturbance.force2: [0.0, -10.0, -20.0]
    damping.K: [0.0, 0.1, 0.9, 1.9]
