// controller.c - the sampled-data loop inside the engine (plugin finrocket.controller).
//
// One instance (declared under <extension>, sized by its config attribute nstate) holds a
// closed loop's whole state per simulation in plugin_state: the law's matrices and states, its
// delay line, the ring of controller outputs the transport delay reads back, the servo's target
// and the IMU's delay line (layout: controller.h). It acts once at every state the simulation
// reaches, through the plugin's advance callback (once per step, after the integrator wrote the
// new state; compute is called at every stage of a Runge-Kutta step and only catches up on a
// state not acted at, the loop's first), so a closed-loop run is one engine call:
//
//   at an instant (a controller or an output sample): the IMU measurement from the state, as
//   finrocket_sim/nonlinear/batch.py forms it (the kinematics of imu_kinematics.c, the
//   attitude relative to the tunnel, gyro bias, noise (the draws handed in with the step's user
//   data), saturation and roll wrap; the IMU's delay);
//   at a controller sample: the law as finrocket_sim/control/interface.py steps it (roll
//   unwrapped, Euler rates, one product [[C, D], [A, B]] (x, v) summed in the order of
//   core/linalg.rows_times, channel and fin saturation, roll resolution, the anti-windup
//   clamp, the delay line);
//   every step: the command of the transport delay's sample plus the disturbance, the rig's
//   servo (range, frame hold, deadband, slew limiter), written to ctrl for the next step.
//
// Every operation is the Python side's, in its order, with its NaN and signed-zero rules
// (np.clip, np.minimum / np.maximum, the float modulo), and the library is built without fused
// multiply-adds (setup.py), so the loop gives the Python loop's bits on the same draws.

#include "controller.h"

#include <math.h>
#include <string.h>

#include <mujoco/mujoco.h>

#include "config.h"
#include "imu_kinematics.h"
#include "sil_table.h"

// numpy's pi (math.pi): the closest double, as M_PI is where a C library defines it
#define PI_DOUBLE 3.141592653589793
#define MAX_LINKS 16
#define MAX_ROWS 256

static const char* controller_attributes[] = {"nstate"};

// --- numpy's rules --------------------------------------------------------------------------

// np.clip(x, lo, hi): x kept when NaN or within (signed zeros kept)
static double np_clip(double x, double lo, double hi) {
  if (isnan(x)) {
    return x;
  }
  return x < lo ? lo : (x > hi ? hi : x);
}


// np.maximum / np.minimum: NaN propagates; on a tie, the second operand
static double np_max(double a, double b) {
  if (isnan(a)) {
    return a;
  }
  if (isnan(b)) {
    return b;
  }
  return a > b ? a : b;
}


static double np_min(double a, double b) {
  if (isnan(a)) {
    return a;
  }
  if (isnan(b)) {
    return b;
  }
  return a < b ? a : b;
}


// a % b of two floats in numpy (the sign of b)
static double np_mod(double a, double b) {
  double mod = fmod(a, b);
  if (b == 0) {
    return mod;
  }
  if (mod != 0) {
    if ((b < 0) != (mod < 0)) {
      mod += b;
    }
  } else {
    mod = copysign(0.0, b);
  }
  return mod;
}


static double np_sign(double x) {
  return x > 0 ? 1.0 : (x < 0 ? -1.0 : (x == 0 ? 0.0 : x));
}


// the roll wrap of the IMU and of the unwrapping: (a + pi) % (2 pi) - pi
static double wrap_pi(double a) {
  return np_mod(a + PI_DOUBLE, 2 * PI_DOUBLE) - PI_DOUBLE;
}


// floor division of integers (numpy's // on int64)
static long floor_div(long a, long b) {
  long q = a / b;
  return (a % b != 0 && ((a < 0) != (b < 0))) ? q - 1 : q;
}


// --- mixing (control/mixing.py) -------------------------------------------------------------

// rows_times(u (3), MIX (4 x 3)): fins (4)
static void mix(const double* st, const double u[3], double fins[4]) {
  const double* M = st + LAW_MIX;
  for (int f = 0; f < 4; f++) {
    double s = u[0] * M[3 * f];
    s = s + u[1] * M[3 * f + 1];
    s = s + u[2] * M[3 * f + 2];
    fins[f] = s;
  }
}


static void unmix(const double* st, const double fins[4], double u[3]) {
  const double* M = st + LAW_UNMIX;
  for (int c = 0; c < 3; c++) {
    double s = fins[0] * M[4 * c];
    for (int f = 1; f < 4; f++) {
      s = s + fins[f] * M[4 * c + f];
    }
    u[c] = s;
  }
}


// commands about the gimbal axes turned into body axes by roll phi
static void resolve(const double u[3], double phi, double out[3]) {
  double c = cos(phi), s = sin(phi);
  double u0 = u[0], u1 = u[1];
  out[0] = c * u0 + s * u1;
  out[1] = -s * u0 + c * u1;
  out[2] = u[2];
}


// --- the IMU (nonlinear/sensors.py, nonlinear/readouts.py: imu_readings) ---------------------

// the sensor values (quat 0..3, gyro 4..6) of the state now
static void imu_sensors(const mjModel* m, const mjData* d, const double* st, double sd[7]) {
  int nlink = (int)st[LAW_NLINK];
  const double* links = st + (long)st[LAW_AT_LINKS];
  int qadr[MAX_LINKS], dadr[MAX_LINKS];
  for (int k = 0; k < nlink; k++) {
    qadr[k] = (int)links[7 * nlink + k];
    dadr[k] = (int)links[8 * nlink + k];
  }
  double rates[3];
  finrocket_imu_read(nlink, links, links + 4 * nlink, qadr, dadr, links + 9 * nlink,
                     st + LAW_TUNNEL_QUAT, st + LAW_SITE_QUAT, st[LAW_CUTOFF], 1, m->nq, m->nv,
                     d->qpos, d->qvel, 7, 0, 4, sd, rates);
}


// what the IMU reports from sensor values: attitude (phi, theta, psi) and gyro
static void imu_report(const double* st, const double sd[7], const double* noise,
                       double att[3], double gyro[3]) {
  const double* a = st + LAW_TUNNEL_INV;
  const double* b = sd;
  double w = a[0] * b[0] - a[1] * b[1] - a[2] * b[2] - a[3] * b[3];
  double x = a[0] * b[1] + a[1] * b[0] + a[2] * b[3] - a[3] * b[2];
  double y = a[0] * b[2] - a[1] * b[3] + a[2] * b[0] + a[3] * b[1];
  double z = a[0] * b[3] + a[1] * b[2] - a[2] * b[1] + a[3] * b[0];
  att[0] = atan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y));
  att[1] = asin(np_clip(2 * (w * y - z * x), -1.0, 1.0));
  att[2] = atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z));
  for (int j = 0; j < 3; j++) {
    gyro[j] = sd[4 + j];
  }
  if (st[LAW_RIG]) {
    double range = st[LAW_GYRO_RANGE];
    for (int j = 0; j < 3; j++) {
      gyro[j] = np_clip(gyro[j] + st[LAW_BIAS + j] + st[LAW_GYRO_NOISE] * noise[j], -range,
                        range);
      att[j] = att[j] + st[LAW_ATTITUDE_NOISE] * noise[3 + j];
    }
    att[0] = wrap_pi(att[0]);
  }
}


// --- the law (control/interface.py: Controller.update) --------------------------------------

// one controller sample of the linear law: the fin commands to apply now
static void law_update(double* st, const double att[3], const double gyro[3],
                       const double ref[3], double applied[4]) {
  int nx = (int)st[LAW_NX], delay = (int)st[LAW_DELAY], nint = (int)st[LAW_NINT];
  int nz = nx + 9 + 3 * delay;
  double* x = st + (long)st[LAW_AT_X];
  double* pending = st + (long)st[LAW_AT_PENDING];
  double* pending_fins = st + (long)st[LAW_AT_PENDING_FINS];
  const double* M = st + (long)st[LAW_AT_MATRIX];

  // measurement conditioning: roll unwrapped, body rates to Euler rates
  double y[6];
  double phi = att[0];
  if (st[LAW_HAVE_PHI]) {
    phi = st[LAW_PHI] + wrap_pi(att[0] - st[LAW_PHI]);
  }
  st[LAW_PHI] = phi;
  st[LAW_HAVE_PHI] = 1;
  double sp = sin(phi), cp = cos(phi);
  double qr = gyro[1] * sp + gyro[2] * cp;
  y[0] = phi;
  y[1] = att[1];
  y[2] = att[2];
  y[3] = gyro[0] + qr * tan(att[1]);
  y[4] = gyro[1] * cp - gyro[2] * sp;
  y[5] = qr / cos(att[1]);

  // (U, x[k+1]) = [[C, D], [A, B]] (x, y, r, pending), summed in order
  double z[MAX_ROWS], out[MAX_ROWS];
  int n = 0;
  for (int i = 0; i < nx; i++) z[n++] = x[i];
  for (int i = 0; i < 6; i++) z[n++] = y[i];
  for (int i = 0; i < 3; i++) z[n++] = ref[i];
  for (int i = 0; i < 3 * delay; i++) z[n++] = pending[i];
  for (int j = 0; j < 3 + nx; j++) {
    const double* row = M + (long)j * nz;
    double s = z[0] * row[0];
    for (int k = 1; k < nz; k++) {
      s = s + z[k] * row[k];
    }
    out[j] = s;
  }
  const double* u = out;
  double* xn = out + 3;

  // saturation: channels, roll resolution, fins
  double u_ch[3], rv[3], fins_raw[4], fins[4], back[3], u_sat[3];
  for (int c = 0; c < 3; c++) {
    u_ch[c] = np_clip(u[c], -st[LAW_CHANNEL_LIMIT + c], st[LAW_CHANNEL_LIMIT + c]);
  }
  double roll = st[LAW_RESOLVE] ? y[0] : 0.0;
  if (st[LAW_LEAD] != 0) {
    roll = y[0] + y[3] * st[LAW_LEAD];  // the roll predicted for when the command has acted
  }
  resolve(u_ch, roll, rv);
  mix(st, rv, fins_raw);
  for (int f = 0; f < 4; f++) {
    fins[f] = np_clip(fins_raw[f], -st[LAW_FIN_LIMIT], st[LAW_FIN_LIMIT]);
  }
  unmix(st, fins, back);
  resolve(back, -roll, u_sat);

  // anti-windup: an integrator keeps its value when its increment drives a saturated
  // channel or fin further past its limit
  const double* ints = st + (long)st[LAW_AT_INTS];
  const double* cint = st + (long)st[LAW_AT_CINT];
  for (int i = 0; i < nint; i++) {
    int idx = (int)ints[i];
    double dx = xn[idx] - x[idx];
    double du[3], dres[3], dfin[4];
    for (int c = 0; c < 3; c++) {
      du[c] = dx * cint[3 * i + c];
    }
    resolve(du, roll, dres);
    mix(st, dres, dfin);
    int frozen = 0;
    for (int c = 0; c < 3; c++) {
      frozen |= du[c] * np_sign(u[c] - u_ch[c]) > 0;
    }
    for (int f = 0; f < 4; f++) {
      frozen |= dfin[f] * np_sign(fins_raw[f] - fins[f]) > 0;
    }
    if (frozen) {
      xn[idx] = x[idx];
    }
  }
  for (int i = 0; i < nx; i++) {
    x[i] = xn[i];
  }

  // delay line
  double* u_applied = st + LAW_U_APPLIED;
  if (delay == 0) {
    memcpy(applied, fins, 4 * sizeof(double));
    memcpy(u_applied, u_sat, 3 * sizeof(double));
  } else {
    memcpy(applied, pending_fins, 4 * sizeof(double));
    memcpy(u_applied, pending, 3 * sizeof(double));
    memmove(pending, pending + 3, 3 * (delay - 1) * sizeof(double));
    memmove(pending_fins, pending_fins + 4, 4 * (delay - 1) * sizeof(double));
    memcpy(pending + 3 * (delay - 1), u_sat, 3 * sizeof(double));
    memcpy(pending_fins + 4 * (delay - 1), fins, 4 * sizeof(double));
  }
}


// one sample of a compiled flight controller: its fin commands, through the delay line; the
// channel commands being applied are the least-squares ones of the fins applied. A failure, a
// NaN or a command past the fin limit is the controller's fault: the fins go neutral (the
// delay line emptied) and stay so
static void sil_update(double* st, double* io, const double att[3], const double gyro[3],
                       const double ref[3], double applied[4]) {
  int delay = (int)st[LAW_DELAY];
  double* pending_fins = st + (long)st[LAW_AT_PENDING_FINS];
  double fins[4] = {0, 0, 0, 0};
  int ok = st[LAW_ARMED] != 2;
  if (ok) {
    double meas[6] = {att[0], att[1], att[2], gyro[0], gyro[1], gyro[2]};
    ok = sil_step((int)st[LAW_SIL] - 1, st + (long)st[LAW_AT_SIL], meas, ref, fins);
    for (int f = 0; f < 4; f++) {
      ok = ok && fabs(fins[f]) <= st[LAW_FIN_LIMIT];  // false for a NaN
    }
  }
  if (!ok) {
    io[IO_FAULT] = 1;
    st[LAW_ARMED] = 2;
    memset(pending_fins, 0, 4 * delay * sizeof(double));
    memset(fins, 0, sizeof(fins));
  }
  if (delay == 0) {
    memcpy(applied, fins, 4 * sizeof(double));
  } else {
    memcpy(applied, pending_fins, 4 * sizeof(double));
    memmove(pending_fins, pending_fins + 4, 4 * (delay - 1) * sizeof(double));
    memcpy(pending_fins + 4 * (delay - 1), fins, 4 * sizeof(double));
  }
  unmix(st, applied, st + LAW_U_APPLIED);
}


// --- the loop at one state ------------------------------------------------------------------

static int frame_start(const double* st, long s) {
  double ratio = st[LAW_FRAME_RATIO];
  if (ratio <= 0 || s == 0) {
    return 1;
  }
  double now = floor((double)s * ratio + 1e-9);
  double before = floor((double)(s - 1) * ratio + 1e-9);
  return now > before;
}


static void act(const mjModel* m, mjData* d, double* st, long s) {
  if (s > (long)st[LAW_LAST]) {
    return;
  }
  double* io = d->userdata;
  long cs = (long)st[LAW_CS], ss = (long)st[LAW_SS];
  double* ring = st + (long)st[LAW_AT_RING];
  long nring = (long)st[LAW_RING];

  // the IMU's sensor values of this instant (at an instant, or every state for the IMU's
  // delay line), and of the instant it reports
  int instant = s % cs == 0 || s % ss == 0;
  long delay = (long)st[LAW_IMU_DELAY];
  double sd[7];
  if (instant || delay > 0) {
    imu_sensors(m, d, st, sd);
  }
  const double* seen = sd;
  if (delay > 0) {
    double* hist = st + (long)st[LAW_AT_IMU];
    memcpy(hist + 7 * (s % (delay + 1)), sd, 7 * sizeof(double));
    seen = hist + 7 * (s < delay ? 0 : (s + 1) % (delay + 1));
  }

  int act_id[4];
  for (int f = 0; f < 4; f++) {
    act_id[f] = (int)st[LAW_ACTUATOR + f];
  }

  if (instant) {
    double att[3], gyro[3];
    imu_report(st, seen, io + IO_NOISE, att, gyro);
    memcpy(io + IO_IMU_EULER, att, 3 * sizeof(double));
    memcpy(io + IO_IMU_GYRO, gyro, 3 * sizeof(double));
    for (int f = 0; f < 4; f++) {
      io[IO_FIN_CTRL + f] = d->ctrl[act_id[f]];
    }
    if (s % cs == 0) {
      double applied[4];
      if (st[LAW_SIL]) {
        sil_update(st, io, att, gyro, io + IO_REF, applied);
      } else {
        law_update(st, att, gyro, io + IO_REF, applied);
      }
      double* slot = ring + 4 * ((s / cs + 1) % nring);
      for (int f = 0; f < 4; f++) {
        slot[f] = isfinite(applied[f]) ? applied[f] : 0.0;  // a law gone bad commands nothing
      }
      memcpy(io + IO_CONTROLLER_FINS, slot, 4 * sizeof(double));
    }
    memcpy(io + IO_U_APPLIED, st + LAW_U_APPLIED, 3 * sizeof(double));
    io[IO_FAULT] = st[LAW_ARMED] == 2;
  }
  // the command of the step from here: the output of sample floor((s - e) / cs), the one held
  // before the first while s < e, plus the disturbance
  long j = floor_div(s - (long)st[LAW_EXTRA], cs) + 1;
  const double* held = j <= 0 ? st + (long)st[LAW_AT_HELD] : ring + 4 * (j % nring);
  double cmd[4];
  for (int f = 0; f < 4; f++) {
    cmd[f] = held[f] + io[IO_DIST + f];
  }
  memcpy(io + IO_COMMAND, cmd, 4 * sizeof(double));
  if (s == (long)st[LAW_LAST]) {
    return;  // the final state: no step follows
  }
  double* command = st + (long)st[LAW_AT_COMMAND];
  if (!st[LAW_RIG]) {
    for (int f = 0; f < 4; f++) {
      command[f] = cmd[f];
      d->ctrl[act_id[f]] = cmd[f];
    }
    return;
  }

  // the rig's servo: range, frame hold and deadband, slew limiter
  double lim = st[LAW_DEFLECTION], dmax = st[LAW_DMAX];
  double* target = st + (long)st[LAW_AT_TARGET];
  int take = frame_start(st, s);
  for (int f = 0; f < 4; f++) {
    command[f] = np_min(np_max(cmd[f], -lim), lim);
    double aim = command[f];
    if (st[LAW_SERVO_ACTIVE]) {
      if (take && fabs(command[f] - target[f]) > st[LAW_DEADBAND]) {
        target[f] = command[f];
      }
      aim = target[f];
    }
    double r = d->ctrl[act_id[f]];
    d->ctrl[act_id[f]] = r + np_min(np_max(aim - r, -dmax), dmax);
  }
}


// --- plugin callbacks -----------------------------------------------------------------------

static int controller_nstate(const mjModel* m, int instance) {
  mjtNum n = 0;
  if (!config_parse_number(config_str(m, instance, "nstate"), &n) || n < LAW_HEADER) {
    return LAW_HEADER;
  }
  return (int)n;
}


static int controller_init(const mjModel* m, mjData* d, int instance) {
  (void)d;
  mjtNum n = 0;
  if (!config_parse_number(config_str(m, instance, "nstate"), &n) || n < LAW_HEADER ||
      n != floor(n)) {
    mju_warning("%s: config attribute 'nstate' must be a whole number >= %d", CONTROLLER_NAME,
                LAW_HEADER);
    return -1;
  }
  if (m->nuserdata < IO_SIZE) {
    mju_warning("%s: the model needs nuserdata >= %d", CONTROLLER_NAME, IO_SIZE);
    return -1;
  }
  return 0;
}


static void controller_reset(const mjModel* m, mjtNum* plugin_state, void* plugin_data,
                             int instance) {
  (void)plugin_data;
  memset(plugin_state, 0, controller_nstate(m, instance) * sizeof(mjtNum));
}


// a state not acted at yet (the loop's first): act; at the other stages of a step, nothing
static void controller_compute(const mjModel* m, mjData* d, int instance, int capability_bit) {
  (void)capability_bit;
  double* st = d->plugin_state + m->plugin_stateadr[instance];
  if (!st[LAW_ARMED] || st[LAW_ACTED] == st[LAW_STEP]) {
    return;
  }
  act(m, d, st, (long)st[LAW_STEP]);
  st[LAW_ACTED] = st[LAW_STEP];
}


// a step is done: act at the state it reached
static void controller_advance(const mjModel* m, mjData* d, int instance) {
  double* st = d->plugin_state + m->plugin_stateadr[instance];
  if (!st[LAW_ARMED]) {
    return;
  }
  st[LAW_STEP] = st[LAW_STEP] + 1;
  act(m, d, st, (long)st[LAW_STEP]);
  st[LAW_ACTED] = st[LAW_STEP];
}


void controller_register(void) {
  mjpPlugin plugin;
  mjp_defaultPlugin(&plugin);
  plugin.name = CONTROLLER_NAME;
  plugin.capabilityflags |= mjPLUGIN_PASSIVE;
  plugin.nattribute = 1;
  plugin.attributes = controller_attributes;
  plugin.nstate = controller_nstate;
  plugin.init = controller_init;
  plugin.reset = controller_reset;
  plugin.compute = controller_compute;
  plugin.advance = controller_advance;
  mjp_registerPlugin(&plugin);
}
