# The paper's K x Ts study under uncertainty (issue 12, docs/uncertainty.md): the payload is
# not 20 N but anywhere in 0..40 N, and each true link mass is within +-10 % of Table 1's,
# unknown to the controller (its model stays the Table 1 arm). 64 Sobol samples per design
# point, the same at every point: 20 K values x 3 sampling times x 64 = 3,840 cases.
#   impulse-sweep run configs/uncertainty.yaml
#   impulse-sweep table results/uncertainty --by damping.K,simulation.sampling_time --stat p50,p95,max --metric peak_err_x
#   impulse-sweep sensitivity configs/uncertainty.yaml --metric peak_err_x --plot sobol.png
name: uncertainty
arm: yang3r
trajectory: {start: [1.0, -0.35, 0.0], end: [0.3, 0.6, 90.0], duration: 2.0}
simulation: {sampling_time: 0.005, t_end: 2.0, max_step: 0.001}
damping: {K: 0.0}
payload: {force: 20.0, known: false}
disturbance: {time: 0.5, force: [0.0, -10.0]}
sweep:
  grid:
    damping.K: {linspace: [0.0, 1.9, 20]}
    simulation.sampling_time: [0.005, 0.01, 0.02]
  sample:
    method: sobol
    n: 64
    seed: 0
    params:
      payload.force: {uniform: [0.0, 40.0]}
      plant.mass1: {uniform: [4.05, 4.95]}
      plant.mass2: {uniform: [3.42, 4.18]}
      plant.mass3: {uniform: [2.88, 3.52]}
