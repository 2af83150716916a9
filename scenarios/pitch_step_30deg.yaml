# A large-amplitude pitch step: U_theta at 30 deg, the end of the identified linear range,
# on the ideal rig. The pitch angle overshoots to about 50 deg, where small-angle
# linearisation no longer holds: compare the backends in summary.json.
name: pitch_step_30deg
description: Pitch step at 30 deg (the linear range's limit), ideal configuration, 13 s.
preset: paper
config: ideal
duration: {value: 13, unit: s}
sample_rate: {value: 100, unit: Hz}
seed: 0
inputs:
  - channel: pitch
    signal: step
    amplitude: {value: 30, unit: deg}
