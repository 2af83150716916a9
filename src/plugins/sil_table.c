// sil_table.c - the registered flight controllers (sil_table.h). Written only by registration
// (from Python, never while an engine call steps); read by the engine's threads.

#include "sil_table.h"

#include <stddef.h>

#define EXPORT __attribute__((visibility("default")))
#define SIL_SLOTS 64

static SilStep sil_steps[SIL_SLOTS];
static int sil_count = 0;

EXPORT int finrocket_sil_register(SilStep step) {
  for (int i = 0; i < sil_count; i++) {
    if (sil_steps[i] == step) {
      return i;  // a library loaded once keeps its slot
    }
  }
  if (sil_count == SIL_SLOTS || step == NULL) {
    return -1;
  }
  sil_steps[sil_count] = step;
  return sil_count++;
}


int sil_step(int slot, void* state, const double measurement[6], const double references[3],
             double fins[4]) {
  if (slot < 0 || slot >= sil_count) {
    return 0;
  }
  return sil_steps[slot](state, measurement, references, fins) == 0;
}
