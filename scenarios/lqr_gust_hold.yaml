# Closed loop: the shipped LQR holds the attitude at zero (no reference) while lateral and
# vertical 1-cosine gusts and seeded turbulence hit the rocket, rig configuration. The
# linear backend has no wind input: it stays at rest (see its notes).
name: lqr_gust_hold
description: LQR attitude hold under lateral/vertical gusts and turbulence, rig configuration.
preset: paper
config: rig
duration: {value: 8, unit: s}
sample_rate: {value: 100, unit: Hz}
seed: 11
controller: ../controllers/lqr.yaml
wind:
  gusts:
    - start: {value: 1, unit: s}
      duration: {value: 1, unit: s}
      peak: {value: [0, 2.0, 0], unit: m/s}
      note: lateral gust, yaw disturbance
    - start: {value: 3.5, unit: s}
      duration: {value: 0.6, unit: s}
      peak: {value: [0, 0, -2.0], unit: m/s}
      note: vertical gust, pitch disturbance
  turbulence:
    intensity: {value: [0.3, 0.3, 0.3], unit: m/s}
    length_scale: {value: 1.5, unit: m}
