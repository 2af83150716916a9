/* lqr.c - the shipped LQR (controllers/lqr.yaml) as flight code against controller.h.
 *
 * The law's numbers come from lqr_gains.h, written from the designed law by
 * finrocket_sim.control.sil.write_gains_header (LQR_NX states, LQR_DELAY samples of
 * computation delay, the (3 + nx) x (nx + 9 + 3 delay) matrix [[C, D], [A, B]] row-major,
 * LQR_INTEGRATORS, LQR_FIN_LIMIT, LQR_RESOLVE_ROLL, the mixing matrices). Every step is
 * the one finrocket_sim/control/interface.py takes, in its order (build without fused
 * multiply-adds: -ffp-contract=off), so this controller flies bit for bit like the file:
 * roll unwrapped across samples, Euler rates from the body rates, the product, channel and
 * fin saturation with roll resolution, the anti-windup clamp; the channel commands it keeps
 * for its own delay states. The fins it returns are those of this sample: the loop's delay
 * line (delay_samples) applies them later.
 */
#include <math.h>
#include <string.h>

#include "controller.h"
#include "lqr_gains.h"

#define NZ (LQR_NX + 9 + 3 * LQR_DELAY)
#define PI_DOUBLE 3.141592653589793

typedef struct {
  double x[LQR_NX];
  double pending[3 * (LQR_DELAY > 0 ? LQR_DELAY : 1)];  /* channel commands, oldest first */
  double phi;
  int have_phi;
} Lqr;

static double clip(double x, double lo, double hi) {
  if (isnan(x)) return x;
  return x < lo ? lo : (x > hi ? hi : x);
}

static double mod_float(double a, double b) { /* numpy's a % b */
  double m = fmod(a, b);
  if (m != 0) {
    if ((b < 0) != (m < 0)) m += b;
  } else {
    m = copysign(0.0, b);
  }
  return m;
}

static double wrap(double a) { return mod_float(a + PI_DOUBLE, 2 * PI_DOUBLE) - PI_DOUBLE; }

static double sign(double x) { return x > 0 ? 1.0 : (x < 0 ? -1.0 : (x == 0 ? 0.0 : x)); }

static void mix(const double u[3], double fins[4]) {
  for (int f = 0; f < 4; f++) {
    double s = u[0] * LQR_MIX[f][0];
    s = s + u[1] * LQR_MIX[f][1];
    s = s + u[2] * LQR_MIX[f][2];
    fins[f] = s;
  }
}

static void resolve(const double u[3], double phi, double out[3]) {
  double c = cos(phi), s = sin(phi);
  double u0 = u[0], u1 = u[1];
  out[0] = c * u0 + s * u1;
  out[1] = -s * u0 + c * u1;
  out[2] = u[2];
}

size_t fc_state_size(void) { return sizeof(Lqr); }

int fc_init(void* state, double period) {
  if (fabs(period - LQR_PERIOD) > 1e-12 * LQR_PERIOD) return 1; /* designed for its rate */
  fc_reset(state);
  return 0;
}

void fc_reset(void* state) { memset(state, 0, sizeof(Lqr)); }

int fc_step(void* state, const double meas[6], const double ref[3], double fins_out[4]) {
  Lqr* c = (Lqr*)state;
  double phi = meas[0];
  if (c->have_phi) phi = c->phi + wrap(meas[0] - c->phi);
  c->phi = phi;
  c->have_phi = 1;
  double sp = sin(phi), cp = cos(phi);
  double qr = meas[4] * sp + meas[5] * cp;
  double y[6] = {phi, meas[1], meas[2], meas[3] + qr * tan(meas[1]), meas[4] * cp - meas[5] * sp,
                 qr / cos(meas[1])};

  double z[NZ], out[3 + LQR_NX];
  int n = 0;
  for (int i = 0; i < LQR_NX; i++) z[n++] = c->x[i];
  for (int i = 0; i < 6; i++) z[n++] = y[i];
  for (int i = 0; i < 3; i++) z[n++] = ref[i];
  for (int i = 0; i < 3 * LQR_DELAY; i++) z[n++] = c->pending[i];
  for (int j = 0; j < 3 + LQR_NX; j++) {
    double s = z[0] * LQR_STEP[j][0];
    for (int k = 1; k < NZ; k++) s = s + z[k] * LQR_STEP[j][k];
    out[j] = s;
  }
  const double* u = out;
  double* xn = out + 3;

  double u_ch[3], rv[3], raw[4], fins[4], back[3], u_sat[3];
  for (int k = 0; k < 3; k++) u_ch[k] = clip(u[k], -LQR_CHANNEL_LIMIT[k], LQR_CHANNEL_LIMIT[k]);
  double roll = LQR_RESOLVE_ROLL ? y[0] : 0.0;
  resolve(u_ch, roll, rv);
  mix(rv, raw);
  for (int f = 0; f < 4; f++) fins[f] = clip(raw[f], -LQR_FIN_LIMIT, LQR_FIN_LIMIT);
  for (int k = 0; k < 3; k++) {
    double s = fins[0] * LQR_UNMIX[k][0];
    for (int f = 1; f < 4; f++) s = s + fins[f] * LQR_UNMIX[k][f];
    back[k] = s;
  }
  resolve(back, -roll, u_sat);

  /* anti-windup: an integrator keeps its value when it drives a saturated output further */
  for (int i = 0; i < LQR_NINT; i++) {
    int idx = LQR_INTEGRATORS[i];
    double dx = xn[idx] - c->x[idx];
    double du[3], dres[3], dfin[4];
    for (int k = 0; k < 3; k++) du[k] = dx * LQR_STEP[k][idx];
    resolve(du, roll, dres);
    mix(dres, dfin);
    int frozen = 0;
    for (int k = 0; k < 3; k++) frozen |= du[k] * sign(u[k] - u_ch[k]) > 0;
    for (int f = 0; f < 4; f++) frozen |= dfin[f] * sign(raw[f] - fins[f]) > 0;
    if (frozen) xn[idx] = c->x[idx];
  }
  memcpy(c->x, xn, sizeof(c->x));
  if (LQR_DELAY > 0) {
    memmove(c->pending, c->pending + 3, 3 * (LQR_DELAY - 1) * sizeof(double));
    memcpy(c->pending + 3 * (LQR_DELAY - 1), u_sat, 3 * sizeof(double));
  }
  memcpy(fins_out, fins, 4 * sizeof(double));
  return 0;
}
