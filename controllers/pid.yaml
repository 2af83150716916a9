# Per-channel PID for the paper preset at 100 Hz with a one-sample computation delay:
# pitch and yaw PID on the angle (derivative on the measurement, 20 ms filter), roll PI
# on the rate. Gains are negative: on the paper's fin patterns a positive U_theta pitches
# the nose down and a positive U_phi rolls negative. See controllers/README.md.
name: pid
description: PID pitch/yaw (angle), PI roll (rate), 100 Hz, one-sample delay
type: pid
rate: {value: 100, unit: Hz}
delay_samples: 1
roll: rate
resolve_roll: true
fin_limit: {value: 25, unit: deg, note: "the fin's lift peaks at 25 deg (rig stall table): more deflection gives less moment; the servo stops at 35 deg"}
pid:
  pitch:
    kp: {value: -1.0, unit: '-', note: fin rad per rad of pitch error}
    ki: {value: -2.0, unit: 1/s}
    kd: {value: -0.6, unit: s}
    derivative_filter: {value: 20, unit: ms}
  yaw:
    kp: {value: -1.0, unit: '-'}
    ki: {value: -2.0, unit: 1/s}
    kd: {value: -0.6, unit: s}
    derivative_filter: {value: 20, unit: ms}
  roll:
    kp: {value: -0.2, unit: s, note: fin rad per rad/s of roll-rate error}
    ki: {value: -0.2, unit: '-'}
