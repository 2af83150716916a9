// aero.c - finrocket.aero: quasi-steady aerodynamics of a four-fin rocket (see aero.h).
//
// Per fin, the air velocity at the centre of pressure (wind minus the point's own velocity,
// rotation included), the angle of attack in the deflected fin frame, lift from the slope or
// the stall table and drag from the polar; per body strip, cross-flow lift, viscous cross-flow
// and a share of the axial drag. The wrench is applied to the rocket body at its origin.

#include "aero.h"

#include <math.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#include <mujoco/mujoco.h>

#include "config.h"

// config attributes of finrocket.aero (must match finrocket_sim/nonlinear/plugins.py)
static const char* const aero_attributes[] = {
  "rho",
  "wind_speed",
  "fin_area",
  "fin_cla",
  "fin_cd0",
  "fin_k",
  "fin_x",
  "fin_r",
  "fin_alpha",
  "fin_cl",
  "deflection",
  "body_x_nose",
  "body_length",
  "body_width",
  "body_nstrips",
  "body_cla",
  "body_cdc",
  "body_cd0",
  "body_axial_area",
  "drag_mode",
};
#define AERO_NATTR ((int)(sizeof(aero_attributes) / sizeof(aero_attributes[0])))

typedef struct {
  ConfigBlock block;        // size, source model (config.h)

  int body;                 // rocket body id (body_plugin == instance)
  int defl_joint;           // 0: deflections from ctrl, 1: from qpos
  int defl_adr[4];          // ctrl index (actuator id) or qpos address of fin1..fin4
  int drag_flow;            // 0: axial drag along body x, 1: along the local flow
  int nstrip;               // body strips
  int ntab;                 // lift-table points (0: linear lift curve)

  mjtNum rho;
  mjtNum fin_cla, fin_cd0, fin_k;
  mjtNum kfin;              // 0.5*rho*fin_area
  mjtNum fin_cg[4], fin_sg[4];   // cos/sin of the roll-mount angle (i-1)*pi/2, exact
  mjtNum fin_p[4][3];       // centres of pressure, body frame
  mjtNum kbl;               // 0.5*rho*A_j*body_cla
  mjtNum kbc;               // 0.5*rho*A_j*body_cdc
  mjtNum kax;               // (dx/L)*0.5*rho*A_x*body_cd0

  // trailing arrays (offsets from the struct start, so that a byte copy stays valid)
  size_t off_strip_x;       // nstrip strip centres
  size_t off_tab;           // ntab alpha, then ntab cl, then ntab slopes
} Aero;


static inline const mjtNum* aero_strip_x(const Aero* a) {
  return (const mjtNum*)((const char*)a + a->off_strip_x);
}


static inline const mjtNum* aero_tab(const Aero* a) {
  return (const mjtNum*)((const char*)a + a->off_tab);
}


// parse and validate the configuration of an aero instance; NULL (reason in err) on failure
static ConfigBlock* aero_parse(ConfigError* err, const mjModel* m, int instance) {
  const char* P = AERO_NAME;
  mjtNum rho, wind_speed, fin_area, fin_cla, fin_cd0, fin_k, fin_x, fin_r;
  mjtNum x_nose, length, width, nstrips_num, body_cla, body_cdc, body_cd0, ax_area;

  struct {
    const char* key;
    mjtNum* value;
  } required[] = {
    {"rho", &rho},
    {"wind_speed", &wind_speed},
    {"fin_area", &fin_area},
    {"fin_cla", &fin_cla},
    {"fin_cd0", &fin_cd0},
    {"fin_k", &fin_k},
    {"fin_x", &fin_x},
    {"fin_r", &fin_r},
    {"body_x_nose", &x_nose},
    {"body_length", &length},
    {"body_width", &width},
    {"body_nstrips", &nstrips_num},
    {"body_cla", &body_cla},
    {"body_cdc", &body_cdc},
    {"body_cd0", &body_cd0},
    {"body_axial_area", &ax_area},
  };
  for (size_t k = 0; k < sizeof(required) / sizeof(required[0]); k++) {
    if (!config_required_number(err, m, instance, P, required[k].key, required[k].value)) {
      return NULL;
    }
  }
  (void)wind_speed;  // only validated here; reset writes the wind state

  if (rho < 0) {
    config_fail(err, "%s: config attribute 'rho' must be >= 0, got %g", P, rho);
    return NULL;
  }
  if (fin_area < 0) {
    config_fail(err, "%s: config attribute 'fin_area' must be >= 0, got %g", P, fin_area);
    return NULL;
  }
  if (length <= 0) {
    config_fail(err, "%s: config attribute 'body_length' must be > 0, got %g", P, length);
    return NULL;
  }
  if (width < 0) {
    config_fail(err, "%s: config attribute 'body_width' must be >= 0, got %g", P, width);
    return NULL;
  }
  if (ax_area < 0) {
    config_fail(err, "%s: config attribute 'body_axial_area' must be >= 0, got %g", P, ax_area);
    return NULL;
  }
  if (nstrips_num < 1 || nstrips_num > 100000 || nstrips_num != floor(nstrips_num)) {
    config_fail(err,
                "%s: config attribute 'body_nstrips' must be an integer in [1, 100000], got %g",
                P, nstrips_num);
    return NULL;
  }
  int nstrip = (int)nstrips_num;

  // keyword attributes
  const char* defl = config_str(m, instance, "deflection");
  int defl_joint;
  if (config_is_blank(defl)) {
    config_fail(err, "%s: required config attribute 'deflection' is missing (ctrl or joint)", P);
    return NULL;
  } else if (config_keyword_is(defl, "ctrl")) {
    defl_joint = 0;
  } else if (config_keyword_is(defl, "joint")) {
    defl_joint = 1;
  } else {
    config_fail(err, "%s: config attribute 'deflection' must be 'ctrl' or 'joint', got '%s'", P,
                defl);
    return NULL;
  }

  const char* dm = config_str(m, instance, "drag_mode");
  int drag_flow;
  if (config_is_blank(dm)) {
    config_fail(err, "%s: required config attribute 'drag_mode' is missing (axial or flow)", P);
    return NULL;
  } else if (config_keyword_is(dm, "axial")) {
    drag_flow = 0;
  } else if (config_keyword_is(dm, "flow")) {
    drag_flow = 1;
  } else {
    config_fail(err, "%s: config attribute 'drag_mode' must be 'axial' or 'flow', got '%s'", P, dm);
    return NULL;
  }

  // optional lift table
  const char* sa = config_str(m, instance, "fin_alpha");
  const char* sc = config_str(m, instance, "fin_cl");
  int na = config_is_blank(sa) ? 0 : config_count_tokens(sa);
  int nc = config_is_blank(sc) ? 0 : config_count_tokens(sc);
  if (na != nc) {
    config_fail(err, "%s: config attributes 'fin_alpha' and 'fin_cl' must have equal length "
                "(got %d and %d)", P, na, nc);
    return NULL;
  }
  int ntab = na;

  // rocket body: the body this instance is attached to
  int body = -1;
  for (int b = 0; b < m->nbody; b++) {
    if (m->body_plugin[b] == instance) {
      if (body >= 0) {
        config_fail(err, "%s: instance is attached to more than one body", P);
        return NULL;
      }
      body = b;
    }
  }
  if (body < 0) {
    config_fail(err, "%s: instance must be attached to the rocket body (<plugin instance=.../> "
                "inside the body)", P);
    return NULL;
  }

  // deflection sources fin1..fin4
  int defl_adr[4];
  for (int i = 0; i < 4; i++) {
    char name[8];
    name[0] = 'f'; name[1] = 'i'; name[2] = 'n'; name[3] = (char)('1' + i); name[4] = '\0';
    if (defl_joint) {
      int jid = mj_name2id(m, mjOBJ_JOINT, name);
      if (jid < 0) {
        config_fail(err, "%s: deflection=joint but there is no joint named '%s'", P, name);
        return NULL;
      }
      if (m->jnt_type[jid] != mjJNT_HINGE) {
        config_fail(err, "%s: joint '%s' must be a hinge", P, name);
        return NULL;
      }
      defl_adr[i] = m->jnt_qposadr[jid];
    } else {
      int aid = mj_name2id(m, mjOBJ_ACTUATOR, name);
      if (aid < 0) {
        config_fail(err, "%s: deflection=ctrl but there is no actuator named '%s'", P, name);
        return NULL;
      }
      defl_adr[i] = aid;
    }
  }

  // allocate struct + trailing arrays
  size_t head = config_align(sizeof(Aero));
  size_t size = head + sizeof(mjtNum) * ((size_t)nstrip + 3 * (size_t)ntab);
  Aero* a = (Aero*)config_block_alloc(err, P, m, instance, size);
  if (!a) {
    return NULL;
  }
  a->off_strip_x = head;
  a->off_tab = head + sizeof(mjtNum) * (size_t)nstrip;
  mjtNum* strip_x = (mjtNum*)((char*)a + a->off_strip_x);
  mjtNum* tab = (mjtNum*)((char*)a + a->off_tab);

  if (ntab) {
    if (!config_parse_list(err, P, "fin_alpha", sa, ntab, tab) ||
        !config_parse_list(err, P, "fin_cl", sc, ntab, tab + ntab)) {
      mju_free(a);
      return NULL;
    }
    for (int k = 0; k < ntab; k++) {
      mjtNum lo = k ? tab[k - 1] : 0;
      if (!(tab[k] > lo) || tab[k] > mjPI) {
        config_fail(err, "%s: config attribute 'fin_alpha' must be strictly increasing in (0, pi]",
                    P);
        mju_free(a);
        return NULL;
      }
      mjtNum cllo = k ? tab[ntab + k - 1] : 0;
      tab[2 * ntab + k] = (tab[ntab + k] - cllo) / (tab[k] - lo);
    }
  }

  a->body = body;
  a->defl_joint = defl_joint;
  for (int i = 0; i < 4; i++) {
    a->defl_adr[i] = defl_adr[i];
  }
  a->drag_flow = drag_flow;
  a->nstrip = nstrip;
  a->ntab = ntab;
  a->rho = rho;
  a->fin_cla = fin_cla;
  a->fin_cd0 = fin_cd0;
  a->fin_k = fin_k;
  a->kfin = 0.5 * rho * fin_area;

  // roll-mount angles 0, pi/2, pi, 3pi/2 with exact cos/sin
  static const mjtNum cg[4] = {1, 0, -1, 0};
  static const mjtNum sg[4] = {0, 1, 0, -1};
  for (int i = 0; i < 4; i++) {
    a->fin_cg[i] = cg[i];
    a->fin_sg[i] = sg[i];
    a->fin_p[i][0] = fin_x;
    a->fin_p[i][1] = fin_r * cg[i];
    a->fin_p[i][2] = fin_r * sg[i];
  }

  mjtNum dx = length / nstrip;
  mjtNum area_j = width * dx;
  a->kbl = 0.5 * rho * area_j * body_cla;
  a->kbc = 0.5 * rho * area_j * body_cdc;
  a->kax = (dx / length) * 0.5 * rho * ax_area * body_cd0;
  for (int j = 0; j < nstrip; j++) {
    strip_x[j] = x_nose - (j + 0.5) * dx;
  }
  return &a->block;
}


// lift coefficient of the (unscaled) fin lift curve
static inline mjtNum aero_cl(const Aero* a, mjtNum alpha) {
  int n = a->ntab;
  if (!n) {
    return a->fin_cla * alpha;
  }
  const mjtNum* ta = aero_tab(a);
  const mjtNum* tc = ta + n;
  const mjtNum* ts = ta + 2 * n;
  mjtNum x = alpha < 0 ? -alpha : alpha;
  mjtNum cl;
  if (x >= ta[n - 1]) {
    cl = tc[n - 1];
  } else {
    int k = 0;
    while (x >= ta[k]) {
      k++;
    }
    cl = k ? tc[k - 1] + (x - ta[k - 1]) * ts[k] : x * ts[0];
  }
  return alpha < 0 ? -cl : cl;
}


static int aero_nstate(const mjModel* m, int instance) {
  (void)m;
  (void)instance;
  return AERO_NSTATE;
}


static int aero_init(const mjModel* m, mjData* d, int instance) {
  return config_block_init(m, d, instance, aero_parse);
}


static void aero_destroy(mjData* d, int instance) {
  config_block_destroy(d, instance);
}


static void aero_copy(mjData* dest, const mjModel* m, const mjData* src, int instance) {
  (void)m;
  config_block_copy(dest, src, instance, AERO_NAME);
}


static void aero_reset(const mjModel* m, mjtNum* plugin_state, void* plugin_data, int instance) {
  (void)plugin_data;
  mjtNum ws = 0;
  const char* s = config_str(m, instance, "wind_speed");
  if (config_is_blank(s) || !config_parse_number(s, &ws)) {
    ws = 0;  // init reports the error
  }
  plugin_state[AERO_WIND_X] = -ws;
  plugin_state[AERO_WIND_Y] = 0;
  plugin_state[AERO_WIND_Z] = 0;
  plugin_state[AERO_FIN_LIFT_SCALE] = 1;
  plugin_state[AERO_BODY_LIFT_SCALE] = 1;
  plugin_state[AERO_DRAG_SCALE] = 1;
}


static void aero_compute(const mjModel* m, mjData* d, int instance, int capability_bit) {
  (void)capability_bit;
  const Aero* a = (const Aero*)config_block_get(m, d, instance, aero_parse);
  if (!a) {
    return;
  }
  const mjtNum* st = d->plugin_state + m->plugin_stateadr[instance];
  const int b = a->body;
  const mjtNum* R = d->xmat + 9 * b;

  // body velocity at the body origin, body frame: [omega(3), v0(3)]. mjOBJ_XBODY, not
  // mjOBJ_BODY: the latter means the inertial frame (xipos, ximat: CoM and principal axes)
  mjtNum vel[6];
  mj_objectVelocity(m, d, mjOBJ_XBODY, b, vel, 1);
  const mjtNum wx = vel[0], wy = vel[1], wz = vel[2];

  // air velocity relative to the body origin, body frame: c = R^T wind - v0
  mjtNum wb[3];
  mju_mulMatTVec3(wb, R, st + AERO_WIND_X);
  const mjtNum cx = wb[0] - vel[3], cy = wb[1] - vel[4], cz = wb[2] - vel[5];

  const mjtNum fin_lift = st[AERO_FIN_LIFT_SCALE];
  const mjtNum body_lift = st[AERO_BODY_LIFT_SCALE];
  const mjtNum drag = st[AERO_DRAG_SCALE];
  const mjtNum* defl = a->defl_joint ? d->qpos : d->ctrl;

  mjtNum Fx = 0, Fy = 0, Fz = 0, Mx = 0, My = 0, Mz = 0;

  // fins
  const mjtNum kl = fin_lift * a->kfin, kd = drag * a->kfin;
  for (int i = 0; i < 4; i++) {
    const mjtNum* p = a->fin_p[i];
    // u = c - omega x p
    mjtNum ux = cx - (wy * p[2] - wz * p[1]);
    mjtNum uy = cy - (wz * p[0] - wx * p[2]);
    mjtNum uz = cz - (wx * p[1] - wy * p[0]);

    // mount frame: Rx(g)^T u
    const mjtNum cg = a->fin_cg[i], sg = a->fin_sg[i];
    mjtNum my = cg * uy + sg * uz;   // span component (ignored by the fin)
    mjtNum mz = -sg * uy + cg * uz;
    (void)my;

    // fin frame: Ry(delta)^T
    mjtNum delta = defl[a->defl_adr[i]];
    mjtNum cd = cos(delta), sd = sin(delta);
    mjtNum fx = cd * ux - sd * mz;
    mjtNum fz = sd * ux + cd * mz;

    mjtNum s2 = fx * fx + fz * fz;
    if (s2 < 1e-24) {
      continue;
    }
    mjtNum s = sqrt(s2);
    mjtNum alpha = atan2(-fz, -fx);
    mjtNum cl = aero_cl(a, alpha);

    // drag polar (unscaled C_L); with a stall table, past the stall the fin is a flat
    // plate in separated flow, whose drag is C_D = 2 sin^2(alpha) (the table's post-stall
    // lift, sin 2 alpha, is the same plate's normal force 2 sin alpha resolved)
    mjtNum cdrag = a->fin_cd0 + a->fin_k * cl * cl;
    if (a->ntab) {
      mjtNum sa = sin(alpha);
      mjtNum plate = 2 * sa * sa;
      cdrag = plate > cdrag ? plate : cdrag;
    }

    // L/s and D/s, with q = 0.5*rho*s^2
    mjtNum ls = kl * s * cl;
    mjtNum ds = kd * s * cdrag;
    mjtNum Fxf = -ls * fz + ds * fx;
    mjtNum Fzf = ls * fx + ds * fz;

    // back to the mount frame (Ry(delta)), then to the body frame (Rx(g)); no span force
    mjtNum gx = cd * Fxf + sd * Fzf;
    mjtNum gz = -sd * Fxf + cd * Fzf;
    mjtNum bx = gx, by = -sg * gz, bz = cg * gz;

    Fx += bx;
    Fy += by;
    Fz += bz;
    Mx += p[1] * bz - p[2] * by;
    My += p[2] * bx - p[0] * bz;
    Mz += p[0] * by - p[1] * bx;
  }

  // body strips at (x_j, 0, 0)
  const mjtNum kbl = body_lift * a->kbl, kbc = drag * a->kbc, kax = drag * a->kax;
  const mjtNum* xs = aero_strip_x(a);
  const int n = a->nstrip;
  if (a->drag_flow) {
    for (int j = 0; j < n; j++) {
      const mjtNum x = xs[j];
      const mjtNum uy = cy - wz * x, uz = cz + wy * x;
      const mjtNum pp2 = uy * uy + uz * uz;
      const mjtNum pp = sqrt(pp2);
      const mjtNum un = sqrt(cx * cx + pp2);
      const mjtNum kp = -kbl * cx + kbc * pp + kax * un;
      const mjtNum fy = kp * uy, fz = kp * uz;
      Fx += kax * un * cx;
      Fy += fy;
      Fz += fz;
      My -= x * fz;
      Mz += x * fy;
    }
  } else {
    for (int j = 0; j < n; j++) {
      const mjtNum x = xs[j];
      const mjtNum uy = cy - wz * x, uz = cz + wy * x;
      const mjtNum pp = sqrt(uy * uy + uz * uz);
      const mjtNum kp = -kbl * cx + kbc * pp;
      const mjtNum fy = kp * uy, fz = kp * uz;
      Fy += fy;
      Fz += fz;
      My -= x * fz;
      Mz += x * fy;
    }
    // axial drag: identical for every strip and acting on the x axis (no moment)
    Fx += n * kax * cx * fabs(cx);
  }

  // to world, apply at the body origin
  const mjtNum Fb[3] = {Fx, Fy, Fz}, Mb[3] = {Mx, My, Mz};
  mjtNum Fw[3], Mw[3];
  mju_mulMatVec3(Fw, R, Fb);
  mju_mulMatVec3(Mw, R, Mb);
  mj_applyFT(m, d, Fw, Mw, d->xpos + 3 * b, b, d->qfrc_passive);
}


void aero_register(void) {
  mjpPlugin plugin;
  mjp_defaultPlugin(&plugin);
  plugin.name = AERO_NAME;
  plugin.capabilityflags |= mjPLUGIN_PASSIVE;
  plugin.nattribute = AERO_NATTR;
  plugin.attributes = aero_attributes;
  plugin.nstate = aero_nstate;
  plugin.init = aero_init;
  plugin.destroy = aero_destroy;
  plugin.copy = aero_copy;
  plugin.reset = aero_reset;
  plugin.compute = aero_compute;
  mjp_registerPlugin(&plugin);
}
