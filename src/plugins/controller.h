// controller.h - the engine-side sampled-data loop (plugin finrocket.controller): the layout of
// its plugin_state and of the per-step user data it reads and writes.
//
// Both layouts are mirrored, name for name and in this order, by
// finrocket_sim/runs/engine_loop.py (LAW_HEADER, LAW_IO), which writes the state before a loop
// and hands the user data to the engine with every step.

#ifndef FINROCKET_CONTROLLER_H_
#define FINROCKET_CONTROLLER_H_

#define CONTROLLER_NAME "finrocket.controller"

// plugin_state: a fixed header, then the sections whose offsets it holds
enum {
  LAW_ARMED = 0,         // 1 once the loop has written the state; 0 after a reset: nothing runs
  LAW_STEP,              // the physics steps done since the loop began (the state is step s)
  LAW_ACTED,             // the last step the loop acted at (-1: none)
  LAW_LAST,              // the loop's final step: nothing is acted on after it
  LAW_NX,                // law states
  LAW_DELAY,             // computation delay [samples]
  LAW_NINT,              // integrator states (anti-windup)
  LAW_CS,                // physics steps per controller sample
  LAW_SS,                // physics steps per output sample
  LAW_EXTRA,             // this run's transport delay [physics steps]
  LAW_RING,              // entries of the ring of controller outputs
  LAW_IMU_DELAY,         // the IMU's delay [physics steps]
  LAW_RIG,               // 1: rig configuration (noise, servo, clipped range); 0: ideal
  LAW_RESOLVE,           // 1: roll resolution
  LAW_SIL,               // 1: the law is a compiled flight controller (sil_controller.h)
  LAW_FIN_LIMIT,         // [rad]
  LAW_CHANNEL_LIMIT,     // 3 [rad]
  LAW_SERVO_ACTIVE = LAW_CHANNEL_LIMIT + 3,  // 1: frame hold or deadband
  LAW_FRAME_RATIO,       // timestep / frame period (0: no frame hold)
  LAW_DEADBAND,          // [rad]
  LAW_DMAX,              // servo slew per physics step [rad]
  LAW_DEFLECTION,        // servo deflection range [rad]
  LAW_GYRO_NOISE,        // [rad/s]
  LAW_ATTITUDE_NOISE,    // [rad]
  LAW_GYRO_RANGE,        // [rad/s]
  LAW_BIAS,              // 3 [rad/s]
  LAW_CUTOFF = LAW_BIAS + 3,  // the gyro sensor's cutoff [rad/s] (0: none)
  LAW_NLINK,             // links of the kinematic chain to the IMU
  LAW_TUNNEL_QUAT,       // 4
  LAW_SITE_QUAT = LAW_TUNNEL_QUAT + 4,  // 4
  LAW_TUNNEL_INV = LAW_SITE_QUAT + 4,   // 4
  LAW_ACTUATOR = LAW_TUNNEL_INV + 4,    // 4 ctrl indices of the fin servos
  LAW_HAVE_PHI = LAW_ACTUATOR + 4,      // 1 once a roll angle is held for unwrapping
  LAW_PHI,               // the last unwrapped roll [rad]
  LAW_U_APPLIED,         // 3 the channel commands being applied [rad]
  LAW_MIX = LAW_U_APPLIED + 3,  // 12 (4 x 3) mixing matrix, row-major
  LAW_UNMIX = LAW_MIX + 12,     // 12 (3 x 4) its left inverse
  LAW_AT_LINKS = LAW_UNMIX + 12,  // offsets of the sections:
  LAW_AT_MATRIX,         // (3 + nx) x (nx + 9 + 3 delay) [[C, D], [A, B]], row-major
  LAW_AT_INTS,           // nint integrator indices
  LAW_AT_CINT,           // nint x 3: C's column of each integrator
  LAW_AT_X,              // nx law states
  LAW_AT_PENDING,        // delay x 3 channel commands in the delay line, oldest first
  LAW_AT_PENDING_FINS,   // delay x 4 fin commands in the delay line
  LAW_AT_RING,           // ring x 4 controller outputs: sample k's at (k + 1) mod ring
  LAW_AT_HELD,           // 4 the command held before the first sample
  LAW_AT_TARGET,         // 4 the servo's target (frame hold, deadband)
  LAW_AT_IMU,            // (imu delay + 1) x 7 sensor values (quat, gyro) of past instants
  LAW_AT_COMMAND,        // 4 the command the servos hold (clipped in rig)
  LAW_AT_SIL,            // the compiled controller's own state
  LAW_LEAD,              // the resolver's lead [s] (0: resolve by the measured roll)
  LAW_HEADER             // size of the header
};

// per-step user data: set by the engine's rollout before step k from the inputs, read and
// written by the loop when it acts at the state that step reaches (k + 1)
enum {
  IO_NOISE = 0,          // 6 standard normal draws of this instant (gyro, attitude)
  IO_REF = 6,            // 3 references of this controller sample
  IO_DIST = 9,           // 4 disturbance of the step from this state [rad]
  IO_IMU_EULER = 13,     // out: 3 IMU attitude [rad]
  IO_IMU_GYRO = 16,      // out: 3 IMU rates [rad/s]
  IO_FIN_CTRL = 19,      // out: 4 the servo references before this state's command
  IO_COMMAND = 23,       // out: 4 the fin command of the step from this state [rad]
  IO_U_APPLIED = 27,     // out: 3 the channel commands being applied [rad]
  IO_CONTROLLER_FINS = 30,  // out: 4 this controller sample's output [rad]
  IO_FAULT = 34,         // out: nonzero once a compiled controller returned a bad command
  IO_SIZE = 35
};

void controller_register(void);

#endif  // FINROCKET_CONTROLLER_H_
