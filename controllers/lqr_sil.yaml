name: lqr_sil
description: controllers/lqr.yaml as compiled flight code (finrocket_sim/sil/examples/lqr.c); build it first with `python -m finrocket_sim.control.sil` (docs/sil.md)
type: sil
library: ../build/sil/liblqr_fc.so
rate: {value: 100, unit: Hz}
delay_samples: 1
roll: rate
fin_limit: {value: 25, unit: deg, note: "lqr.yaml's own limit: the example saturates there, so a command past it is a fault"}
