# The paper's roll experiment (Eq. 47): U_phi = [-20 -20 -20 -20] deg. The paper reports
# roll over 0-30 s (peak rate 1483 deg/s), so this runs 30 s.
name: paper_roll_step
description: Eq. (47) roll input U_phi = [-20 -20 -20 -20] deg, 30 s (Sec. V-B).
preset: paper
config: rig
duration: {value: 30, unit: s}
sample_rate: {value: 100, unit: Hz}
seed: 0
inputs:
  - channel: roll           # fin pattern U_phi = [1 1 1 1]
    signal: step
    amplitude: {value: -20, unit: deg}
