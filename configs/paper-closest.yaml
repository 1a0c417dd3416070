# The documented variant of the paper's study whose Table 2 comes closest to the published one
# (`impulse-sweep compare` on configs/paper-variants.yaml; docs/paper-comparison.md): the
# paper's setup with rotor inertias twice the link inertias, the impulse delivered as a torque
# held over the sampling interval, and a position term (lambda = 30 1/s) in the impulse law.
name: paper-closest
arm: yang3r
trajectory: {start: [1.0, -0.35, 0.0], end: [0.3, 0.6, 90.0], duration: 2.0, profile: quintic, elbow: up}
simulation: {sampling_time: 0.005, t_end: 2.0, max_step: 0.001}
controller: {rotor_inertia: [2.0, 1.2, 0.2], position_gain: 30.0, impulse_mode: hold}
damping: {K: 0.0}
payload: {force: 20.0, known: false}
disturbance: {time: 0.5, torque: [0.0, 0.0, 0.0], force: [0.0, -10.0]}
sweep:
  grid:
    damping.K: {linspace: [0.0, 1.9, 20]}
    simulation.sampling_time: [0.005, 0.01, 0.02]
