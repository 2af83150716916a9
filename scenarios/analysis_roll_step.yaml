# The analysis step of Eq. (45): U_phi = [1 1 1 1] times a 1 deg step, on the ideal rig (the
# conditions the linear model assumes). Long enough to settle (pitch/yaw 2 % settling is
# about 13.7 s, the roll-rate lag about 5.5 s).
name: analysis_roll_step
description: Eq. (45) analysis step, U_phi at 1 deg per unit, ideal configuration.
preset: paper
config: ideal
duration: {value: 40, unit: s}
sample_rate: {value: 100, unit: Hz}
seed: 0
inputs:
  - channel: roll
    signal: step
    amplitude: {value: 1, unit: deg}
