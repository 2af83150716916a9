# The paper's yaw experiment (Eq. 47): U_psi = [0 8 0 -8] deg held for 13 s.
name: paper_yaw_step
description: Eq. (47) yaw input U_psi = [0 8 0 -8] deg, held 13 s (Sec. V-A).
preset: paper
config: rig
duration: {value: 13, unit: s}
sample_rate: {value: 100, unit: Hz}
seed: 0
inputs:
  - channel: yaw            # fin pattern U_psi = [0 1 0 -1]
    signal: step
    amplitude: {value: 8, unit: deg}
