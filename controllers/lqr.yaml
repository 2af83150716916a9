# Discrete LQR with integral action for the paper preset at 100 Hz, designed at load time
# on the paper's linear model with the preset's servo and a one-sample computation delay.
# Weights by Bryson's rule: the largest acceptable value of each state and command.
# See controllers/README.md and docs/control.md.
name: lqr
description: LQR + integral action (pitch, yaw angle; roll rate), 100 Hz, one-sample delay
type: lqr
preset: paper
rate: {value: 100, unit: Hz}
delay_samples: 1
roll: rate
resolve_roll: true
fin_limit: {value: 25, unit: deg, note: "the fin's lift peaks at 25 deg (rig stall table): more deflection gives less moment; the servo stops at 35 deg"}
lqr:
  servo: params
  feedforward: false   # the integrators carry the steady state (less overshoot)
  max_state:
    theta: {value: 5, unit: deg}
    psi: {value: 5, unit: deg}
    thetadot: {value: 10, unit: deg/s}
    psidot: {value: 10, unit: deg/s}
    phidot: {value: 30, unit: deg/s}
    int_theta: {value: 2, unit: deg s}
    int_psi: {value: 2, unit: deg s}
    int_phidot: {value: 5, unit: deg}
  max_input:
    U_theta: {value: 5, unit: deg}
    U_psi: {value: 5, unit: deg}
    U_phi: {value: 5, unit: deg}
