# The LQR (controllers/lqr.yaml, designed once on the nominal `paper` preset) flying the
# 10 deg pitch step of scenarios/lqr_pitch_step.yaml on `rig`, under the uncertainty of
# paper_pitch_dispersion.yaml (the values the preset had to assume) plus the servo's speed
# and damping and the computation delay. The summary counts the rigs that meet the targets. Ranges: see sweeps/README.md.
name: lqr_pitch_robustness
description: Closed-loop LQR 10 deg pitch step on the rig, assumed parameters, servo and delay dispersed.
# the scenario `finrocket-sim run` flies: its controller and its one reference step
scenario: ../scenarios/lqr_pitch_step.yaml
targets:
  settling_time: {value: 2.0, unit: s}
  overshoot: {value: 15, unit: "%"}
  steady_state_error: {value: 0.2, unit: deg}
runs: 256
seed: 2
chunk: 64
vary:
  # the open-loop dispersion's uncertainty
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
  # the servo's damping and rotor inertia, and the computation delay
  servo.kv: {distribution: uniform, low: -30, high: 30, unit: "%"}
  servo.armature: {distribution: uniform, low: -30, high: 30, unit: "%"}
  controller.delay: {distribution: uniform, low: 10, high: 20, unit: ms}
keep: {what: trajectories, downsample: 5}
