# The paper's pitch experiment (U_theta = [8 0 -8 0] deg held 13 s, on `rig`) under the
# uncertainty of the values the `paper` preset had to assume (finrocket_sim/params/presets/
# paper.yaml marks them `source: assumed`). Ranges: see sweeps/README.md.
name: paper_pitch_dispersion
description: Paper pitch step on the rig, assumed parameters dispersed.
scenario: ../scenarios/paper_pitch_step.yaml
runs: 256
seed: 1
chunk: 64
vary:
  air.density: {distribution: truncated_normal, mean: 1.204, std: 0.02, low: 1.14, high: 1.26, unit: kg/m^3}
  body.width: {distribution: uniform, low: -5, high: 5, unit: "%"}
  body.crossflow_cdc: {distribution: uniform, low: 0.0, high: 1.2, unit: "-"}
  fins.drag_cd0: {distribution: uniform, low: 0.01, high: 0.04, unit: "-"}
  gimbal.pitch.coulomb: {distribution: truncated_normal, mean: 0.003, std: 0.001, low: 0.001, high: 0.004, unit: N m}
  gimbal.pitch.static: {distribution: uniform, low: 0.004, high: 0.006, unit: N m}
  gimbal.pitch.damping: {distribution: lognormal, median: 0.0001, sigma: 0.7, unit: N m s/rad}
  gimbal.pitch_ring_mass: {distribution: uniform, low: -20, high: 20, unit: "%"}
  servo.kp: {distribution: truncated_normal, mean: 0, std: 15, low: -40, high: 40, unit: "%"}
  servo.rate_limit: {distribution: uniform, low: 400, high: 800, unit: deg/s}
  fin.bias: {distribution: normal, mean: 0, std: 0.3, unit: deg}
metrics:
  axes: [pitch]
keep: {what: trajectories, downsample: 10}
