// finrocket_plugins.c - MuJoCo engine plugins for finrocket-sim.
//
// Registers two passive-force plugins:
//   finrocket.aero      quasi-steady aerodynamics of a four-fin rocket (fins + body strips)
//   finrocket.stribeck  Stribeck drop of bearing friction on top of the joints' frictionloss
//
// Conventions (aircraft): the rocket body's own MuJoCo frame is the body frame, origin at the CM,
// x forward (nose), y right, z down. Wind is given in the world frame in plugin_state. SI units.
//
// Per-mjData memory: each instance keeps its parsed configuration (a pure function of the model)
// in d->plugin_data, allocated in init, freed in destroy, duplicated in copy. compute never
// allocates and never looks up names, unless it is called with a model other than the one the
// configuration was parsed from (e.g. mujoco.rollout or Batch.set_models with several models):
// then the configuration is parsed again from that model, once per switch.

#include <ctype.h>
#include <stdarg.h>
#include <stdio.h>
#include <math.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#include <mujoco/mujoco.h>

#define AERO_NAME "finrocket.aero"
#define STRIB_NAME "finrocket.stribeck"

// plugin_state layout of finrocket.aero (must match finrocket_sim/nonlinear/plugins.py AERO_STATE)
enum {
  AERO_WIND_X = 0,
  AERO_WIND_Y,
  AERO_WIND_Z,
  AERO_FIN_LIFT_SCALE,
  AERO_BODY_LIFT_SCALE,
  AERO_DRAG_SCALE,
  AERO_NSTATE
};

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

// config attributes of finrocket.stribeck
static const char* const strib_attributes[] = {
  "joints",
  "static",
  "coulomb",
  "stribeck_velocity",
};
#define STRIB_NATTR ((int)(sizeof(strib_attributes) / sizeof(strib_attributes[0])))

#define MAX_NAME 1024  // longest joint/actuator name accepted in a list


//---------------------------------- config parsing helpers ----------------------------------------

// error message of a failed configuration parse
typedef struct {
  char msg[600];
} Err;


static void seterr(Err* err, const char* fmt, ...) mjPRINTFLIKE(2, 3);

static void seterr(Err* err, const char* fmt, ...) {
  va_list args;
  va_start(args, fmt);
  vsnprintf(err->msg, sizeof(err->msg), fmt, args);
  va_end(args);
}

// name of a plugin instance, for messages
static const char* instance_name(const mjModel* m, int instance) {
  const char* name = mj_id2name(m, mjOBJ_PLUGIN, instance);
  return name ? name : "(unnamed)";
}


// 1 if s is NULL or holds only whitespace
static int is_blank(const char* s) {
  if (!s) {
    return 1;
  }
  while (*s) {
    if (!isspace((unsigned char)*s)) {
      return 0;
    }
    s++;
  }
  return 1;
}


// raw config string of an attribute ("" if absent); NULL only for an unknown attribute name
static const char* config_str(const mjModel* m, int instance, const char* key) {
  return mj_getPluginConfig(m, instance, key);
}


// parse one finite number that fills the whole string (surrounding whitespace allowed)
static int parse_number(const char* s, mjtNum* out) {
  char* end = NULL;
  double v = strtod(s, &end);
  if (end == s) {
    return 0;
  }
  while (*end) {
    if (!isspace((unsigned char)*end)) {
      return 0;
    }
    end++;
  }
  if (!isfinite(v)) {
    return 0;
  }
  *out = (mjtNum)v;
  return 1;
}


// required scalar attribute; on failure set err and return 0
static int get_required(Err* err, const mjModel* m, int instance, const char* plugin,
                        const char* key, mjtNum* out) {
  const char* s = config_str(m, instance, key);
  if (is_blank(s)) {
    seterr(err, "%s: required config attribute '%s' is missing", plugin, key);
    return 0;
  }
  if (!parse_number(s, out)) {
    seterr(err, "%s: config attribute '%s' = '%s' is not a finite number", plugin, key, s);
    return 0;
  }
  return 1;
}


// count whitespace-separated tokens
static int count_tokens(const char* s) {
  int n = 0;
  if (!s) {
    return 0;
  }
  while (*s) {
    while (*s && isspace((unsigned char)*s)) {
      s++;
    }
    if (!*s) {
      break;
    }
    n++;
    while (*s && !isspace((unsigned char)*s)) {
      s++;
    }
  }
  return n;
}


// copy the next whitespace-separated token of *s into buf (size bufsz), advance *s;
// return token length, 0 if no token is left, -1 if the token does not fit
static int next_token(const char** s, char* buf, int bufsz) {
  const char* p = *s;
  while (*p && isspace((unsigned char)*p)) {
    p++;
  }
  int len = 0;
  while (p[len] && !isspace((unsigned char)p[len])) {
    len++;
  }
  *s = p + len;
  if (len == 0) {
    return 0;
  }
  if (len >= bufsz) {
    return -1;
  }
  memcpy(buf, p, (size_t)len);
  buf[len] = '\0';
  return len;
}


// 1 if s, without surrounding whitespace, equals kw
static int keyword_is(const char* s, const char* kw) {
  char buf[32];
  const char* p = s;
  if (next_token(&p, buf, (int)sizeof(buf)) <= 0 || !is_blank(p)) {
    return 0;
  }
  return strcmp(buf, kw) == 0;
}


// parse a list of exactly n numbers into out; on failure set err and return 0
static int parse_list(Err* err, const char* plugin, const char* key, const char* s, int n,
                      mjtNum* out) {
  char buf[128];
  const char* p = s;
  for (int i = 0; i < n; i++) {
    int len = next_token(&p, buf, (int)sizeof(buf));
    if (len <= 0 || !parse_number(buf, out + i)) {
      seterr(err, "%s: config attribute '%s' = '%s': entry %d is not a finite number",
                  plugin, key, s, i + 1);
      return 0;
    }
  }
  return 1;
}


// 1 if a and b are equal up to a relative 1e-9 (string round-off of the same value)
static int nearly_equal(mjtNum a, mjtNum b) {
  mjtNum scale = fabs(a) > fabs(b) ? fabs(a) : fabs(b);
  return fabs(a - b) <= 1e-9 * (scale > 1 ? scale : 1);
}


//---------------------------------- finrocket.aero ------------------------------------------------

typedef struct {
  size_t size;              // bytes of this allocation (struct + trailing arrays)
  const mjModel* model;     // model this configuration was parsed from
  const char* attr;         // that model's config string of the instance (identity check only)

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
static Aero* aero_parse(Err* err, const mjModel* m, int instance) {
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
    if (!get_required(err, m, instance, P, required[k].key, required[k].value)) {
      return NULL;
    }
  }
  (void)wind_speed;  // only validated here; reset writes the wind state

  if (rho < 0) {
    seterr(err, "%s: config attribute 'rho' must be >= 0, got %g", P, rho);
    return NULL;
  }
  if (fin_area < 0) {
    seterr(err, "%s: config attribute 'fin_area' must be >= 0, got %g", P, fin_area);
    return NULL;
  }
  if (length <= 0) {
    seterr(err, "%s: config attribute 'body_length' must be > 0, got %g", P, length);
    return NULL;
  }
  if (width < 0) {
    seterr(err, "%s: config attribute 'body_width' must be >= 0, got %g", P, width);
    return NULL;
  }
  if (ax_area < 0) {
    seterr(err, "%s: config attribute 'body_axial_area' must be >= 0, got %g", P, ax_area);
    return NULL;
  }
  if (nstrips_num < 1 || nstrips_num > 100000 || nstrips_num != floor(nstrips_num)) {
    seterr(err, "%s: config attribute 'body_nstrips' must be an integer in [1, 100000], got %g",
                P, nstrips_num);
    return NULL;
  }
  int nstrip = (int)nstrips_num;

  // keyword attributes
  const char* defl = config_str(m, instance, "deflection");
  int defl_joint;
  if (is_blank(defl)) {
    seterr(err, "%s: required config attribute 'deflection' is missing (ctrl or joint)", P);
    return NULL;
  } else if (keyword_is(defl, "ctrl")) {
    defl_joint = 0;
  } else if (keyword_is(defl, "joint")) {
    defl_joint = 1;
  } else {
    seterr(err, "%s: config attribute 'deflection' must be 'ctrl' or 'joint', got '%s'", P,
                defl);
    return NULL;
  }

  const char* dm = config_str(m, instance, "drag_mode");
  int drag_flow;
  if (is_blank(dm)) {
    seterr(err, "%s: required config attribute 'drag_mode' is missing (axial or flow)", P);
    return NULL;
  } else if (keyword_is(dm, "axial")) {
    drag_flow = 0;
  } else if (keyword_is(dm, "flow")) {
    drag_flow = 1;
  } else {
    seterr(err, "%s: config attribute 'drag_mode' must be 'axial' or 'flow', got '%s'", P, dm);
    return NULL;
  }

  // optional lift table
  const char* sa = config_str(m, instance, "fin_alpha");
  const char* sc = config_str(m, instance, "fin_cl");
  int na = is_blank(sa) ? 0 : count_tokens(sa);
  int nc = is_blank(sc) ? 0 : count_tokens(sc);
  if (na != nc) {
    seterr(err, "%s: config attributes 'fin_alpha' and 'fin_cl' must have equal length "
                "(got %d and %d)", P, na, nc);
    return NULL;
  }
  int ntab = na;

  // rocket body: the body this instance is attached to
  int body = -1;
  for (int b = 0; b < m->nbody; b++) {
    if (m->body_plugin[b] == instance) {
      if (body >= 0) {
        seterr(err, "%s: instance is attached to more than one body", P);
        return NULL;
      }
      body = b;
    }
  }
  if (body < 0) {
    seterr(err, "%s: instance must be attached to the rocket body (<plugin instance=.../> "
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
        seterr(err, "%s: deflection=joint but there is no joint named '%s'", P, name);
        return NULL;
      }
      if (m->jnt_type[jid] != mjJNT_HINGE) {
        seterr(err, "%s: joint '%s' must be a hinge", P, name);
        return NULL;
      }
      defl_adr[i] = m->jnt_qposadr[jid];
    } else {
      int aid = mj_name2id(m, mjOBJ_ACTUATOR, name);
      if (aid < 0) {
        seterr(err, "%s: deflection=ctrl but there is no actuator named '%s'", P, name);
        return NULL;
      }
      defl_adr[i] = aid;
    }
  }

  // allocate struct + trailing arrays
  size_t head = (sizeof(Aero) + sizeof(mjtNum) - 1) / sizeof(mjtNum) * sizeof(mjtNum);
  size_t size = head + sizeof(mjtNum) * ((size_t)nstrip + 3 * (size_t)ntab);
  Aero* a = (Aero*)mju_malloc(size);
  if (!a) {
    seterr(err, "%s: out of memory", P);
    return NULL;
  }
  memset(a, 0, size);
  a->size = size;
  a->model = m;
  a->attr = m->plugin_attr + m->plugin_attradr[instance];
  a->off_strip_x = head;
  a->off_tab = head + sizeof(mjtNum) * (size_t)nstrip;
  mjtNum* strip_x = (mjtNum*)((char*)a + a->off_strip_x);
  mjtNum* tab = (mjtNum*)((char*)a + a->off_tab);

  if (ntab) {
    if (!parse_list(err, P, "fin_alpha", sa, ntab, tab) ||
        !parse_list(err, P, "fin_cl", sc, ntab, tab + ntab)) {
      mju_free(a);
      return NULL;
    }
    for (int k = 0; k < ntab; k++) {
      mjtNum lo = k ? tab[k - 1] : 0;
      if (!(tab[k] > lo) || tab[k] > mjPI) {
        seterr(err, "%s: config attribute 'fin_alpha' must be strictly increasing in (0, pi]",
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
  return a;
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
  Err err = {{0}};
  Aero* a = aero_parse(&err, m, instance);
  if (!a) {
    mju_error("%s (plugin instance '%s')", err.msg, instance_name(m, instance));
    return -1;
  }
  d->plugin_data[instance] = (uintptr_t)a;
  return 0;
}


static void aero_destroy(mjData* d, int instance) {
  mju_free((void*)d->plugin_data[instance]);
  d->plugin_data[instance] = 0;
}


// duplicate an Aero block (its arrays are stored by offset, so a byte copy is complete)
static Aero* aero_clone(const Aero* src) {
  Aero* a = (Aero*)mju_malloc(src->size);
  if (a) {
    memcpy(a, src, src->size);
  }
  return a;
}


static void aero_copy(mjData* dest, const mjModel* m, const mjData* src, int instance) {
  (void)m;
  const Aero* s = (const Aero*)src->plugin_data[instance];
  Aero* old = (Aero*)dest->plugin_data[instance];
  if (s == old) {
    return;
  }
  if (!s) {
    return;
  }
  if (old && old->size == s->size) {
    memcpy(old, s, s->size);
    return;
  }
  Aero* a = aero_clone(s);
  if (!a) {
    mju_error("%s: out of memory in copy", AERO_NAME);
    return;
  }
  mju_free(old);
  dest->plugin_data[instance] = (uintptr_t)a;
}


static void aero_reset(const mjModel* m, mjtNum* plugin_state, void* plugin_data, int instance) {
  (void)plugin_data;
  mjtNum ws = 0;
  const char* s = config_str(m, instance, "wind_speed");
  if (is_blank(s) || !parse_number(s, &ws)) {
    ws = 0;  // init reports the error
  }
  plugin_state[AERO_WIND_X] = -ws;
  plugin_state[AERO_WIND_Y] = 0;
  plugin_state[AERO_WIND_Z] = 0;
  plugin_state[AERO_FIN_LIFT_SCALE] = 1;
  plugin_state[AERO_BODY_LIFT_SCALE] = 1;
  plugin_state[AERO_DRAG_SCALE] = 1;
}


// configuration for model m: re-parsed only if d is used with another model than its own
static const Aero* aero_get(const mjModel* m, mjData* d, int instance) {
  Aero* a = (Aero*)d->plugin_data[instance];
  if (a && a->model == m && a->attr == m->plugin_attr + m->plugin_attradr[instance]) {
    return a;
  }
  Err err = {{0}};
  Aero* fresh = aero_parse(&err, m, instance);
  if (!fresh) {
    mju_error("%s (plugin instance '%s')", err.msg, instance_name(m, instance));
    return NULL;
  }
  mju_free(a);
  d->plugin_data[instance] = (uintptr_t)fresh;
  return fresh;
}


static void aero_compute(const mjModel* m, mjData* d, int instance, int capability_bit) {
  (void)capability_bit;
  const Aero* a = aero_get(m, d, instance);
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


//---------------------------------- finrocket.stribeck --------------------------------------------

typedef struct {
  size_t size;
  const mjModel* model;
  const char* attr;
  int n;                    // number of joints
  size_t off;               // offset of: int dof[n] (padded), then mjtNum dF[n], inv_ws[n]
} Strib;


static inline const int* strib_dof(const Strib* s) {
  return (const int*)((const char*)s + s->off);
}


static inline const mjtNum* strib_num(const Strib* s) {
  size_t ioff = (sizeof(int) * (size_t)s->n + sizeof(mjtNum) - 1) / sizeof(mjtNum) *
                sizeof(mjtNum);
  return (const mjtNum*)((const char*)s + s->off + ioff);
}


static Strib* strib_parse(Err* err, const mjModel* m, int instance) {
  const char* P = STRIB_NAME;
  const char* sj = config_str(m, instance, "joints");
  const char* ss = config_str(m, instance, "static");
  const char* sc = config_str(m, instance, "coulomb");
  const char* sw = config_str(m, instance, "stribeck_velocity");
  const char* keys[4] = {"joints", "static", "coulomb", "stribeck_velocity"};
  const char* vals[4] = {sj, ss, sc, sw};
  for (int k = 0; k < 4; k++) {
    if (is_blank(vals[k])) {
      seterr(err, "%s: required config attribute '%s' is missing", P, keys[k]);
      return NULL;
    }
  }
  int n = count_tokens(sj);
  for (int k = 1; k < 4; k++) {
    int nk = count_tokens(vals[k]);
    if (nk != n) {
      seterr(err, "%s: config attribute '%s' has %d entries, 'joints' has %d", P, keys[k], nk,
                  n);
      return NULL;
    }
  }

  size_t head = (sizeof(Strib) + sizeof(mjtNum) - 1) / sizeof(mjtNum) * sizeof(mjtNum);
  size_t ioff = (sizeof(int) * (size_t)n + sizeof(mjtNum) - 1) / sizeof(mjtNum) * sizeof(mjtNum);
  size_t size = head + ioff + 2 * sizeof(mjtNum) * (size_t)n;
  Strib* s = (Strib*)mju_malloc(size);
  if (!s) {
    seterr(err, "%s: out of memory", P);
    return NULL;
  }
  memset(s, 0, size);
  s->size = size;
  s->model = m;
  s->attr = m->plugin_attr + m->plugin_attradr[instance];
  s->n = n;
  s->off = head;
  int* dof = (int*)((char*)s + head);
  mjtNum* dF = (mjtNum*)((char*)s + head + ioff);
  mjtNum* inv_ws = dF + n;

  mjtNum* tmp = (mjtNum*)mju_malloc(sizeof(mjtNum) * 3 * (size_t)(n ? n : 1));
  if (!tmp) {
    mju_free(s);
    seterr(err, "%s: out of memory", P);
    return NULL;
  }
  mjtNum* fs = tmp;
  mjtNum* fc = tmp + n;
  mjtNum* ws = tmp + 2 * n;
  int ok = parse_list(err, P, "static", ss, n, fs) && parse_list(err, P, "coulomb", sc, n, fc) &&
           parse_list(err, P, "stribeck_velocity", sw, n, ws);

  const char* p = sj;
  char name[MAX_NAME];
  for (int k = 0; ok && k < n; k++) {
    if (next_token(&p, name, MAX_NAME) <= 0) {
      seterr(err, "%s: joint name %d in 'joints' is too long", P, k + 1);
      ok = 0;
      break;
    }
    int jid = mj_name2id(m, mjOBJ_JOINT, name);
    if (jid < 0) {
      seterr(err, "%s: config attribute 'joints': no joint named '%s'", P, name);
      ok = 0;
      break;
    }
    if (m->jnt_type[jid] != mjJNT_HINGE && m->jnt_type[jid] != mjJNT_SLIDE) {
      seterr(err, "%s: joint '%s' must be a hinge (or slide)", P, name);
      ok = 0;
      break;
    }
    int da = m->jnt_dofadr[jid];
    if (!nearly_equal(fs[k], m->dof_frictionloss[da])) {
      seterr(err, "%s: 'static' = %.17g for joint '%s' must equal its frictionloss %.17g", P,
                  fs[k], name, m->dof_frictionloss[da]);
      ok = 0;
      break;
    }
    if (!(fc[k] >= 0 && fc[k] <= fs[k])) {
      seterr(err, "%s: 'coulomb' = %g for joint '%s' must be in [0, static = %g]", P, fc[k],
                  name, fs[k]);
      ok = 0;
      break;
    }
    if (!(ws[k] > 0)) {
      seterr(err, "%s: 'stribeck_velocity' = %g for joint '%s' must be > 0", P, ws[k], name);
      ok = 0;
      break;
    }
    dof[k] = da;
    dF[k] = fs[k] - fc[k];
    inv_ws[k] = 1 / ws[k];
  }
  mju_free(tmp);
  if (!ok) {
    mju_free(s);
    return NULL;
  }
  return s;
}


static int strib_nstate(const mjModel* m, int instance) {
  (void)m;
  (void)instance;
  return 0;
}


static int strib_init(const mjModel* m, mjData* d, int instance) {
  Err err = {{0}};
  Strib* s = strib_parse(&err, m, instance);
  if (!s) {
    mju_error("%s (plugin instance '%s')", err.msg, instance_name(m, instance));
    return -1;
  }
  d->plugin_data[instance] = (uintptr_t)s;
  return 0;
}


static void strib_destroy(mjData* d, int instance) {
  mju_free((void*)d->plugin_data[instance]);
  d->plugin_data[instance] = 0;
}


static void strib_copy(mjData* dest, const mjModel* m, const mjData* src, int instance) {
  (void)m;
  const Strib* s = (const Strib*)src->plugin_data[instance];
  Strib* old = (Strib*)dest->plugin_data[instance];
  if (s == old || !s) {
    return;
  }
  if (old && old->size == s->size) {
    memcpy(old, s, s->size);
    return;
  }
  Strib* c = (Strib*)mju_malloc(s->size);
  if (!c) {
    mju_error("%s: out of memory in copy", STRIB_NAME);
    return;
  }
  memcpy(c, s, s->size);
  mju_free(old);
  dest->plugin_data[instance] = (uintptr_t)c;
}


static void strib_reset(const mjModel* m, mjtNum* plugin_state, void* plugin_data,
                        int instance) {
  (void)m;
  (void)plugin_state;
  (void)plugin_data;
  (void)instance;
}


static const Strib* strib_get(const mjModel* m, mjData* d, int instance) {
  Strib* s = (Strib*)d->plugin_data[instance];
  if (s && s->model == m && s->attr == m->plugin_attr + m->plugin_attradr[instance]) {
    return s;
  }
  Err err = {{0}};
  Strib* fresh = strib_parse(&err, m, instance);
  if (!fresh) {
    mju_error("%s (plugin instance '%s')", err.msg, instance_name(m, instance));
    return NULL;
  }
  mju_free(s);
  d->plugin_data[instance] = (uintptr_t)fresh;
  return fresh;
}


static void strib_compute(const mjModel* m, mjData* d, int instance, int capability_bit) {
  (void)capability_bit;
  const Strib* s = strib_get(m, d, instance);
  if (!s) {
    return;
  }
  const int* dof = strib_dof(s);
  const mjtNum* dF = strib_num(s);
  const mjtNum* inv_ws = dF + s->n;
  for (int k = 0; k < s->n; k++) {
    const mjtNum w = d->qvel[dof[k]];
    if (w == 0) {
      continue;
    }
    const mjtNum r = w * inv_ws[k];
    const mjtNum f = dF[k] * -expm1(-r * r);   // (F_s - F_c) * (1 - exp(-(w/w_s)^2))
    d->qfrc_passive[dof[k]] += w > 0 ? f : -f;
  }
}


//---------------------------------- registration --------------------------------------------------

mjPLUGIN_LIB_INIT(finrocket_plugins) {
  mjpPlugin aero;
  mjp_defaultPlugin(&aero);
  aero.name = AERO_NAME;
  aero.capabilityflags |= mjPLUGIN_PASSIVE;
  aero.nattribute = AERO_NATTR;
  aero.attributes = aero_attributes;
  aero.nstate = aero_nstate;
  aero.init = aero_init;
  aero.destroy = aero_destroy;
  aero.copy = aero_copy;
  aero.reset = aero_reset;
  aero.compute = aero_compute;
  mjp_registerPlugin(&aero);

  mjpPlugin strib;
  mjp_defaultPlugin(&strib);
  strib.name = STRIB_NAME;
  strib.capabilityflags |= mjPLUGIN_PASSIVE;
  strib.nattribute = STRIB_NATTR;
  strib.attributes = strib_attributes;
  strib.nstate = strib_nstate;
  strib.init = strib_init;
  strib.destroy = strib_destroy;
  strib.copy = strib_copy;
  strib.reset = strib_reset;
  strib.compute = strib_compute;
  mjp_registerPlugin(&strib);
}
