# Closed loop: the shipped PID (controllers/pid.yaml) tracks a 10 deg pitch reference
# step on the rig configuration (friction, servo slew, stall, IMU noise and limits).
# Targets (docs/control.md): 2 % settling <= 2.0 s, overshoot <= 15 %, steady-state
# error <= 0.2 deg.
name: pid_pitch_step
description: PID, 10 deg pitch reference step at 0.5 s, rig configuration.
preset: paper
config: rig
duration: {value: 5, unit: s}
sample_rate: {value: 100, unit: Hz}
seed: 0
controller: ../controllers/pid.yaml
references:
  - track: pitch
    signal: step
    amplitude: {value: 10, unit: deg}
    start: {value: 0.5, unit: s}
