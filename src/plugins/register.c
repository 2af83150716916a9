// register.c - the library's registration: loading the finrocket plugin library
// (mujoco.mj_loadPluginLibrary) registers its three plugins (aero, stribeck, controller).
//
// Per-mjData memory: each instance keeps its parsed configuration (a pure function of the model)
// in d->plugin_data, allocated in init, freed in destroy, duplicated in copy (config.h). compute
// never allocates and never looks up names, unless it is called with a model other than the one
// the configuration was parsed from: then the configuration is parsed again from that model,
// once per switch (so a batch whose simulations have models of their own gives each its own
// MjData, finrocket_sim/nonlinear/batch.py).

#include <mujoco/mujoco.h>

#include "aero.h"
#include "controller.h"
#include "stribeck.h"

mjPLUGIN_LIB_INIT(finrocket_plugins) {
  aero_register();
  stribeck_register();
  controller_register();
}
