# Every wind feature on a small pitch step in the rig configuration: a faster tunnel from
# 4 s, a lateral 1-cosine gust, seeded turbulence. The linear backend runs at the mean air
# speed and says in its notes what it ignored.
name: gusty_pitch
description: Pitch ramp and step under wind steps, a gust and seeded turbulence (rig).
preset: paper
config: rig
duration: {value: 8, unit: s}
sample_rate: {value: 100, unit: Hz}
seed: 7
inputs:
  - channel: pitch
    signal: ramp
    amplitude: {value: 4, unit: deg}
    start: {value: 0.5, unit: s}
    duration: {value: 1, unit: s}
  - fin: 2
    signal: step
    amplitude: {value: 1, unit: deg}
    start: {value: 5, unit: s}
    stop: {value: 6, unit: s}
wind:
  speed: {value: 13.2, unit: m/s}
  constant: {value: [0, 0, 0], unit: m/s}
  steps:
    - time: {value: 4, unit: s}
      change: {value: [1.5, 0, 0], unit: m/s}
  gusts:
    - start: {value: 2, unit: s}
      duration: {value: 0.8, unit: s}
      peak: {value: [0, 1.0, 0], unit: m/s}
  turbulence:
    intensity: {value: [0.3, 0.2, 0.2], unit: m/s}
    length_scale: {value: 1.5, unit: m}
initial_state:
  euler: {value: [0, 2, 0], unit: deg}
  euler_rates: {value: [0, 0, 0], unit: deg/s}
