// sil_table.h - the compiled flight controllers the engine-side loop can fly (software in the
// loop): their step functions, registered by finrocket_sim/control/sil.py before a loop.

#ifndef FINROCKET_SIL_TABLE_H_
#define FINROCKET_SIL_TABLE_H_

// the step function of finrocket_sim/sil/controller.h
typedef int (*SilStep)(void* state, const double measurement[6], const double references[3],
                       double fins[4]);

// register a step function; returns its slot (>= 0), or -1 when the table is full
int finrocket_sil_register(SilStep step);

// one sample of the controller in slot on its state; 1 when it returned success
int sil_step(int slot, void* state, const double measurement[6], const double references[3],
             double fins[4]);

#endif  // FINROCKET_SIL_TABLE_H_
