// stribeck.c - finrocket.stribeck: Stribeck drop of bearing friction (see stribeck.h).
//
// MuJoCo's frictionloss constraint holds each listed joint still up to its static level F_s
// and resists sliding with F_s. This plugin adds sign(w) (F_s - F_c) (1 - exp(-(w/w_s)^2)), so
// that the sliding friction falls from F_s at rest to the Coulomb level F_c when fast.

#include "stribeck.h"

#include <math.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#include <mujoco/mujoco.h>

#include "config.h"

// config attributes of finrocket.stribeck
static const char* const strib_attributes[] = {
  "joints",
  "static",
  "coulomb",
  "stribeck_velocity",
};
#define STRIB_NATTR ((int)(sizeof(strib_attributes) / sizeof(strib_attributes[0])))
#define MAX_NAME 1024  // longest joint name accepted in the list

// MuJoCo's XML writer (MjSpec.to_xml) prints joint numbers with 6 significant digits, a relative
// rounding of at most 5e-6; the config string keeps every digit. 'static' must equal the joint's
// frictionloss up to that rounding, so a model written back to XML loads again; a genuine
// mismatch (another value) is still refused.
#define XML_ROUNDING 1e-5


// 1 if a and b agree to the precision of MuJoCo's XML writer
static int same_to_xml_precision(mjtNum a, mjtNum b) {
  mjtNum scale = fabs(a) > fabs(b) ? fabs(a) : fabs(b);
  return fabs(a - b) <= XML_ROUNDING * scale;
}


typedef struct {
  ConfigBlock block;        // size, source model (config.h)
  int n;                    // number of joints
  size_t off;               // offset of: int dof[n] (padded), then mjtNum dF[n], inv_ws[n]
} Strib;


static inline const int* strib_dof(const Strib* s) {
  return (const int*)((const char*)s + s->off);
}


static inline const mjtNum* strib_num(const Strib* s) {
  size_t ioff = config_align(sizeof(int) * (size_t)s->n);
  return (const mjtNum*)((const char*)s + s->off + ioff);
}


static ConfigBlock* strib_parse(ConfigError* err, const mjModel* m, int instance) {
  const char* P = STRIBECK_NAME;
  const char* sj = config_str(m, instance, "joints");
  const char* ss = config_str(m, instance, "static");
  const char* sc = config_str(m, instance, "coulomb");
  const char* sw = config_str(m, instance, "stribeck_velocity");
  const char* keys[4] = {"joints", "static", "coulomb", "stribeck_velocity"};
  const char* vals[4] = {sj, ss, sc, sw};
  for (int k = 0; k < 4; k++) {
    if (config_is_blank(vals[k])) {
      config_fail(err, "%s: required config attribute '%s' is missing", P, keys[k]);
      return NULL;
    }
  }
  int n = config_count_tokens(sj);
  for (int k = 1; k < 4; k++) {
    int nk = config_count_tokens(vals[k]);
    if (nk != n) {
      config_fail(err, "%s: config attribute '%s' has %d entries, 'joints' has %d", P, keys[k],
                  nk, n);
      return NULL;
    }
  }

  size_t head = config_align(sizeof(Strib));
  size_t ioff = config_align(sizeof(int) * (size_t)n);
  size_t size = head + ioff + 2 * sizeof(mjtNum) * (size_t)n;
  Strib* s = (Strib*)config_block_alloc(err, P, m, instance, size);
  if (!s) {
    return NULL;
  }
  s->n = n;
  s->off = head;
  int* dof = (int*)((char*)s + head);
  mjtNum* dF = (mjtNum*)((char*)s + head + ioff);
  mjtNum* inv_ws = dF + n;

  mjtNum* tmp = (mjtNum*)mju_malloc(sizeof(mjtNum) * 3 * (size_t)(n ? n : 1));
  if (!tmp) {
    mju_free(s);
    config_fail(err, "%s: out of memory", P);
    return NULL;
  }
  mjtNum* fs = tmp;
  mjtNum* fc = tmp + n;
  mjtNum* ws = tmp + 2 * n;
  int ok = config_parse_list(err, P, "static", ss, n, fs) &&
           config_parse_list(err, P, "coulomb", sc, n, fc) &&
           config_parse_list(err, P, "stribeck_velocity", sw, n, ws);

  const char* p = sj;
  char name[MAX_NAME];
  for (int k = 0; ok && k < n; k++) {
    if (config_next_token(&p, name, MAX_NAME) <= 0) {
      config_fail(err, "%s: joint name %d in 'joints' is too long", P, k + 1);
      ok = 0;
      break;
    }
    int jid = mj_name2id(m, mjOBJ_JOINT, name);
    if (jid < 0) {
      config_fail(err, "%s: config attribute 'joints': no joint named '%s'", P, name);
      ok = 0;
      break;
    }
    if (m->jnt_type[jid] != mjJNT_HINGE && m->jnt_type[jid] != mjJNT_SLIDE) {
      config_fail(err, "%s: joint '%s' must be a hinge (or slide)", P, name);
      ok = 0;
      break;
    }
    int da = m->jnt_dofadr[jid];
    const mjtNum frictionloss = m->dof_frictionloss[da];
    if (!same_to_xml_precision(fs[k], frictionloss)) {
      config_fail(err, "%s: 'static' = %.17g for joint '%s' must equal its frictionloss %.17g", P,
                  fs[k], name, frictionloss);
      ok = 0;
      break;
    }
    if (!(fc[k] >= 0 && fc[k] <= fs[k])) {
      config_fail(err, "%s: 'coulomb' = %g for joint '%s' must be in [0, static = %g]", P, fc[k],
                  name, fs[k]);
      ok = 0;
      break;
    }
    if (!(ws[k] > 0)) {
      config_fail(err, "%s: 'stribeck_velocity' = %g for joint '%s' must be > 0", P, ws[k], name);
      ok = 0;
      break;
    }
    dof[k] = da;
    // the drop starts from the level the frictionloss constraint holds, so that fast sliding
    // meets exactly F_c; within the XML writer's rounding F_c may exceed it: no drop then
    dF[k] = frictionloss > fc[k] ? frictionloss - fc[k] : 0;
    inv_ws[k] = 1 / ws[k];
  }
  mju_free(tmp);
  if (!ok) {
    mju_free(s);
    return NULL;
  }
  return &s->block;
}


static int strib_nstate(const mjModel* m, int instance) {
  (void)m;
  (void)instance;
  return 0;
}


static int strib_init(const mjModel* m, mjData* d, int instance) {
  return config_block_init(m, d, instance, strib_parse);
}


static void strib_destroy(mjData* d, int instance) {
  config_block_destroy(d, instance);
}


static void strib_copy(mjData* dest, const mjModel* m, const mjData* src, int instance) {
  (void)m;
  config_block_copy(dest, src, instance, STRIBECK_NAME);
}


static void strib_reset(const mjModel* m, mjtNum* plugin_state, void* plugin_data,
                        int instance) {
  (void)m;
  (void)plugin_state;
  (void)plugin_data;
  (void)instance;
}


static void strib_compute(const mjModel* m, mjData* d, int instance, int capability_bit) {
  (void)capability_bit;
  const Strib* s = (const Strib*)config_block_get(m, d, instance, strib_parse);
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


void stribeck_register(void) {
  mjpPlugin plugin;
  mjp_defaultPlugin(&plugin);
  plugin.name = STRIBECK_NAME;
  plugin.capabilityflags |= mjPLUGIN_PASSIVE;
  plugin.nattribute = STRIB_NATTR;
  plugin.attributes = strib_attributes;
  plugin.nstate = strib_nstate;
  plugin.init = strib_init;
  plugin.destroy = strib_destroy;
  plugin.copy = strib_copy;
  plugin.reset = strib_reset;
  plugin.compute = strib_compute;
  mjp_registerPlugin(&plugin);
}
