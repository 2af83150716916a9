# A logarithmic pitch chirp for the frequency response (metrics.frequency_response_estimate):
# 0.05 to 3 Hz over 60 s around the pitch mode (about 0.45 Hz), 2 deg, ideal rig.
name: pitch_chirp
description: Pitch chirp 0.05-3 Hz, 2 deg, 60 s, then 10 s of ring-down, for the frequency response.
preset: paper
config: ideal
duration: {value: 70, unit: s}
sample_rate: {value: 100, unit: Hz}
seed: 0
inputs:
  - channel: pitch
    signal: chirp
    amplitude: {value: 2, unit: deg}
    start: {value: 1, unit: s}
    duration: {value: 60, unit: s}
    f0: {value: 0.05, unit: Hz}
    f1: {value: 3, unit: Hz}
    sweep: logarithmic
