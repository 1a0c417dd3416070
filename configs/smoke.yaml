# Smoke sweep, run end to end in CI (run -> cases.parquet -> contour): the paper's setup
# (configs/paper.yaml: Table 1 arm, 20 N unknown payload, a 10 N downward tip force from 0.5 s)
# on a 4 x 3 grid of K x Ts, 12 cases, a fraction of a second on one core.
name: smoke
arm: yang3r
trajectory: {start: [1.0, -0.35, 0.0], end: [0.3, 0.6, 90.0], duration: 2.0, profile: quintic, elbow: up}
simulation: {sampling_time: 0.005, t_end: 2.0, max_step: 0.001}
controller: {position_gain: 0.0, impulse_mode: instant}
damping: {K: 0.0}
payload: {force: 20.0, known: false}
disturbance: {time: 0.5, torque: [0.0, 0.0, 0.0], force: [0.0, -10.0]}
sweep:
  grid:
    damping.K: [0.0, 0.5, 1.0, 1.9]
    simulation.sampling_time: [0.005, 0.01, 0.02]
