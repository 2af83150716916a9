# The paper's pitch experiment (Eq. 47): U_theta = [8 0 -8 0] deg held for 13 s
# ("the settling time expected from the step response"), on the rig configuration:
# the nonlinear simulator stands in for the rig (HILS), the linear model for the SILS.
name: paper_pitch_step
description: Eq. (47) pitch input U_theta = [8 0 -8 0] deg, held 13 s (Sec. V-A).
preset: paper
config: rig
duration: {value: 13, unit: s}
sample_rate: {value: 100, unit: Hz}
seed: 0
inputs:
  - channel: pitch          # fin pattern U_theta = [1 0 -1 0]
    signal: step
    amplitude: {value: 8, unit: deg}
