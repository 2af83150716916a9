// stribeck.h - finrocket.stribeck: Stribeck drop of bearing friction on top of the joints'
// frictionloss.
//
// A passive-force plugin whose instance needs no body (declare it under <extension> only).

#ifndef FINROCKET_PLUGINS_STRIBECK_H_
#define FINROCKET_PLUGINS_STRIBECK_H_

#define STRIBECK_NAME "finrocket.stribeck"

// register finrocket.stribeck with MuJoCo
void stribeck_register(void);

#endif  // FINROCKET_PLUGINS_STRIBECK_H_
