# Closed loop while spinning: the shipped LQR (controllers/lqr.yaml, its pitch and yaw
# commands resolved by the measured roll angle) spins the rig up to 720 deg/s, then takes
# a 5 deg pitch step while the rocket turns twice a second. The fins reach 720 deg/s about
# 3.7 s after the roll step (their 25 deg limit); the pitch step comes 1.1 s later.
# The linear model has no spin (its fins do not turn with the roll, it has no gyroscopic
# coupling): its run notes say so. docs/spin.md has the margins about this spin.
name: lqr_spin_hold
description: LQR, 720 deg/s roll-rate step at 0.2 s, 5 deg pitch step at 5 s while spinning, rig configuration.
preset: paper
config: rig
duration: {value: 9, unit: s}
sample_rate: {value: 100, unit: Hz}
seed: 0
controller: ../controllers/lqr.yaml
references:
  - track: roll_rate
    signal: step
    amplitude: {value: 720, unit: deg/s}
    start: {value: 0.2, unit: s}
  - track: pitch
    signal: step
    amplitude: {value: 5, unit: deg}
    start: {value: 5.0, unit: s}
