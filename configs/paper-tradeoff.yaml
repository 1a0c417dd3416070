# A sweep with a real trade-off between tracking error and correction impulse (issue 9,
# docs/paper-comparison.md, "The paper's question"): the paper's setup (configs/paper.yaml,
# K = 0) with a position term lambda in the impulse law (J = I_r (e_dot + lambda e)), the rotor
# inertia I_r of eq. 20 from 0.25 to 2 times the link inertias, and the paper's three sampling
# times: 10 x 8 x 3 = 240 cases, a few seconds on 2 cores. Large lambda with large I_r
# diverges (those cases are kept, marked diverged, and never compete).
#   impulse-sweep pareto results/paper-tradeoff --minimize peak_err_x --minimize correction_impulse
name: paper-tradeoff
arm: yang3r
trajectory: {start: [1.0, -0.35, 0.0], end: [0.3, 0.6, 90.0], duration: 2.0, profile: quintic, elbow: up}
simulation: {sampling_time: 0.005, t_end: 2.0, max_step: 0.001}
controller: {position_gain: 0.0, impulse_mode: instant}
damping: {K: 0.0}
payload: {force: 20.0, known: false}
disturbance: {time: 0.5, torque: [0.0, 0.0, 0.0], force: [0.0, -10.0]}
sweep:
  grid:
    controller.position_gain: [0.0, 1.0, 2.0, 5.0, 10.0, 20.0, 30.0, 50.0, 100.0, 200.0]
    controller.rotor_inertia:
      - [0.25, 0.15, 0.025]
      - [0.5, 0.3, 0.05]
      - [0.75, 0.45, 0.075]
      - [1.0, 0.6, 0.1]
      - [1.25, 0.75, 0.125]
      - [1.5, 0.9, 0.15]
      - [1.75, 1.05, 0.175]
      - [2.0, 1.2, 0.2]
    simulation.sampling_time: [0.005, 0.01, 0.02]
