# Closed loop: the shipped LQR holds a 360 deg/s roll-rate reference on the rig
# configuration, against the roll bearing's dry friction (breakaway needs about 15 deg of
# average fin deflection, the linear model would need 3 deg); pitch and yaw are held at 0.
name: lqr_roll_rate
description: LQR, 360 deg/s roll-rate reference step at 0.5 s, rig configuration.
preset: paper
config: rig
duration: {value: 6, unit: s}
sample_rate: {value: 100, unit: Hz}
seed: 0
controller: ../controllers/lqr.yaml
references:
  - track: roll_rate
    signal: step
    amplitude: {value: 360, unit: deg/s}
    start: {value: 0.5, unit: s}
