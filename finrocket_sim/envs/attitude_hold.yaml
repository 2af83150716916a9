# finrocket-sim environment task 'attitude_hold' (finrocket_sim.envs; see docs/env.md).
# Every value: {value, unit}; value a number (fixed) or [low, high] (drawn per episode).
name: attitude_hold
description: "Hold the trim attitude from a random initial attitude and rates, through gusts and turbulence."
time_limit: {value: 5.0, unit: 's'}
control_timestep: {value: 10, unit: 'ms'}
initial:
  roll: {value: [-10, 10], unit: 'deg'}
  pitch: {value: [-10, 10], unit: 'deg'}
  yaw: {value: [-10, 10], unit: 'deg'}
  roll_rate: {value: [-30, 30], unit: 'deg/s'}
  pitch_rate: {value: [-30, 30], unit: 'deg/s'}
  yaw_rate: {value: [-30, 30], unit: 'deg/s'}
reference:
  roll: {value: 0.0, unit: 'deg', note: "target attitude (3-2-1 angles); a range draws one per episode"}
  pitch: {value: 0.0, unit: 'deg'}
  yaw: {value: 0.0, unit: 'deg'}
reward:
  angle_tolerance: {value: 1.0, unit: 'deg', note: "reward 1 within this rotation angle of the target"}
  angle_margin: {value: 15.0, unit: 'deg', note: "beyond it a Gaussian falls to 0.1 at this distance"}
  rate_tolerance: {value: 5.0, unit: 'deg/s', note: "full calm bonus below this body-rate magnitude"}
  rate_margin: {value: 60.0, unit: 'deg/s', note: "calm bonus falls to 0.1 this far beyond"}
  control_weight: {value: 0.2, unit: '-', note: "share of the reward given for small fin commands"}
randomise:
  fin_lift_scale: {value: [0.85, 1.15], unit: '-', note: "fin lift-curve slope, per episode"}
  body_lift_scale: {value: [0.8, 1.2], unit: '-', note: "body cross-flow lift slope"}
  drag_scale: {value: [0.8, 1.2], unit: '-', note: "every drag coefficient (fins and body)"}
  air_speed_scale: {value: [0.9, 1.1], unit: '-', note: "tunnel air speed, on the preset's"}
  friction_scale: {value: [0.8, 1.2], unit: '-', note: "bearings' static friction; the Stribeck drop stays the preset's, so the low end must keep sliding friction >= 0 (>= 0.5 for the paper preset's roll bearing)"}
  damping_scale: {value: [0.5, 2.0], unit: '-', note: "bearings' viscous damping"}
  servo_bandwidth_scale: {value: [0.8, 1.2], unit: '-', note: "servo natural frequency (kp x s^2, kv x s: damping ratio kept); rig only"}
  imu_noise_scale: {value: [0.5, 2.0], unit: '-', note: "gyro and attitude noise, on the preset's; rig only (ideal: perfect IMU)"}
  turbulence_intensity: {value: [0.1, 0.4], unit: 'm/s'}
  turbulence_length_scale: {value: 0.5, unit: 'm'}
  gust_count: {value: [1, 3], unit: '-'}
  gust_peak: {value: [0.5, 2.0], unit: 'm/s', note: "1-cosine gusts across the flow, random direction"}
  gust_duration: {value: [0.3, 1.0], unit: 's'}
