/* controller.h - the flight controller interface of finrocket-sim (software in the loop).
 *
 * A flight controller compiled against this header, as a shared library, flies the linear
 * model, the nonlinear rig (inside the engine: docs/sil.md) and `rig drive` through a
 * controller file:
 *
 *     type: sil
 *     library: path/to/libfc.so        # relative to the controller file
 *     rate: {value: 100, unit: Hz}
 *     delay_samples: 1                 # the loop's computation delay of its fin commands
 *     roll: rate                       # what references[2] is: rate (phidot) or angle (phi)
 *     fin_limit: {value: 25, unit: deg}  # a command past it is the controller's fault
 *
 * Plain C99. The host owns every controller's state: fc_state_size bytes, 8-byte aligned,
 * one block per simulation (a batch of runs steps many at once, from several threads: keep
 * nothing in globals). fc_step must not allocate, block or print.
 *
 * Units: SI, radians. measurement: the IMU's attitude (phi, theta, psi) as 3-2-1 angles
 * relative to the tunnel, roll wrapped to +-pi, and its body rates (p, q, r) [rad/s];
 * references: (theta, psi, phidot or phi) at this sample; fins: the four fin commands
 * [rad] to apply (fin1..fin4, docs/control.md's mixing).
 */
#ifndef FINROCKET_SIL_CONTROLLER_H_
#define FINROCKET_SIL_CONTROLLER_H_

#include <stddef.h>

#define FC_INTERFACE_VERSION 1

#ifdef __cplusplus
extern "C" {
#endif

/* bytes of one controller's state (at most 65536) */
size_t fc_state_size(void);

/* prepare a state for the sample period [s]; 0 when ready, anything else refuses the file */
int fc_init(void* state, double period);

/* back to the state fc_init left */
void fc_reset(void* state);

/* one sample: 0 when fins holds four finite commands within the file's fin_limit; anything
 * else (or a NaN, or a command past the limit) is a fault: the fins go neutral */
int fc_step(void* state, const double measurement[6], const double references[3],
            double fins[4]);

#ifdef __cplusplus
}
#endif

#endif /* FINROCKET_SIL_CONTROLLER_H_ */
