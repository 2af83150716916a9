# A yaw doublet: +5 deg for 1 s, then -5 deg for 1 s, starting at 1 s; rig configuration.
name: yaw_doublet
description: Yaw doublet +-5 deg, 1 s each half, rig configuration.
preset: paper
config: rig
duration: {value: 12, unit: s}
sample_rate: {value: 100, unit: Hz}
seed: 0
inputs:
  - channel: yaw
    signal: doublet
    amplitude: {value: 5, unit: deg}
    start: {value: 1, unit: s}
    width: {value: 1, unit: s}
