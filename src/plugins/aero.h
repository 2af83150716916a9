// aero.h - finrocket.aero: quasi-steady aerodynamics of a four-fin rocket (fins + body strips).
//
// A passive-force plugin whose instance is attached to the rocket body. Conventions (aircraft):
// the rocket body's own MuJoCo frame is the body frame, origin at the CM, x forward (nose),
// y right, z down. The wind is given in the world frame in plugin_state. SI units.

#ifndef FINROCKET_PLUGINS_AERO_H_
#define FINROCKET_PLUGINS_AERO_H_

#define AERO_NAME "finrocket.aero"

// plugin_state layout (must match finrocket_sim/nonlinear/plugins.py AERO_STATE)
enum {
  AERO_WIND_X = 0,
  AERO_WIND_Y,
  AERO_WIND_Z,
  AERO_FIN_LIFT_SCALE,
  AERO_BODY_LIFT_SCALE,
  AERO_DRAG_SCALE,
  AERO_NSTATE
};

// register finrocket.aero with MuJoCo
void aero_register(void);

#endif  // FINROCKET_PLUGINS_AERO_H_
