# finrocket-sim environment task 'roll_rate_track' (finrocket_sim.envs; see docs/env.md).
# Every value: {value, unit}; value a number (fixed) or [low, high] (drawn per episode).
name: roll_rate_track
description: "Follow random steps of the body roll-rate reference against the roll bearing's friction (static friction holds the rocket below about 15 deg average deflection)."
time_limit: {value: 10.0, unit: 's'}
control_timestep: {value: 10, unit: 'ms'}
initial:
  roll: {value: [-180, 180], unit: 'deg'}
  pitch: {value: [-3, 3], unit: 'deg'}
  yaw: {value: [-3, 3], unit: 'deg'}
  roll_rate: {value: 0.0, unit: 'deg/s'}
  pitch_rate: {value: [-5, 5], unit: 'deg/s'}
  yaw_rate: {value: [-5, 5], unit: 'deg/s'}
reference:
  roll_rate: {value: [-720, 720], unit: 'deg/s', note: "each reference step drawn uniformly"}
  hold: {value: [2.0, 4.0], unit: 's', note: "how long each reference is held"}
reward:
  tolerance: {value: 20.0, unit: 'deg/s', note: "reward 1 within +-tolerance of the reference"}
  margin: {value: 200.0, unit: 'deg/s', note: "beyond the tolerance a Gaussian falls to 0.1 at this distance"}
  control_weight: {value: 0.1, unit: '-', note: "share of the reward given for small fin commands"}
randomise:
  fin_lift_scale: {value: [0.85, 1.15], unit: '-', note: "fin lift-curve slope, per episode"}
  body_lift_scale: {value: [0.8, 1.2], unit: '-', note: "body cross-flow lift slope"}
  drag_scale: {value: [0.8, 1.2], unit: '-', note: "every drag coefficient (fins and body)"}
  air_speed_scale: {value: [0.9, 1.1], unit: '-', note: "tunnel air speed, on the preset's"}
  friction_scale: {value: [0.8, 1.2], unit: '-', note: "bearings' static friction; the Stribeck drop stays the preset's, so the low end must keep sliding friction >= 0 (>= 0.5 for the paper preset's roll bearing)"}
  damping_scale: {value: [0.5, 2.0], unit: '-', note: "bearings' viscous damping"}
  servo_bandwidth_scale: {value: [0.8, 1.2], unit: '-', note: "servo natural frequency (kp x s^2, kv x s: damping ratio kept); rig only"}
  imu_noise_scale: {value: [0.5, 2.0], unit: '-', note: "gyro and attitude noise, on the preset's; rig only (ideal: perfect IMU)"}
  turbulence_intensity: {value: [0.0, 0.2], unit: 'm/s'}
  turbulence_length_scale: {value: 0.5, unit: 'm'}
  gust_count: {value: [0, 1], unit: '-'}
  gust_peak: {value: [0.0, 1.0], unit: 'm/s'}
  gust_duration: {value: [0.3, 1.0], unit: 's'}
