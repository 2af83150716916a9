// config.c - config attribute parsing and the per-mjData configuration block (see config.h).

#include "config.h"

#include <ctype.h>
#include <math.h>
#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <mujoco/mujoco.h>


void config_fail(ConfigError* err, const char* fmt, ...) {
  va_list args;
  va_start(args, fmt);
  vsnprintf(err->msg, sizeof(err->msg), fmt, args);
  va_end(args);
}


const char* config_instance_name(const mjModel* m, int instance) {
  const char* name = mj_id2name(m, mjOBJ_PLUGIN, instance);
  return name ? name : "(unnamed)";
}


int config_is_blank(const char* s) {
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


const char* config_str(const mjModel* m, int instance, const char* key) {
  return mj_getPluginConfig(m, instance, key);
}


int config_parse_number(const char* s, mjtNum* out) {
  char* end = NULL;
  double v = strtod(s, &end);
  if (end == s) {
    return 0;
  }
  if (!config_is_blank(end)) {
    return 0;
  }
  if (!isfinite(v)) {
    return 0;
  }
  *out = (mjtNum)v;
  return 1;
}


int config_required_number(ConfigError* err, const mjModel* m, int instance,
                           const char* plugin, const char* key, mjtNum* out) {
  const char* s = config_str(m, instance, key);
  if (config_is_blank(s)) {
    config_fail(err, "%s: required config attribute '%s' is missing", plugin, key);
    return 0;
  }
  if (!config_parse_number(s, out)) {
    config_fail(err, "%s: config attribute '%s' = '%s' is not a finite number", plugin, key, s);
    return 0;
  }
  return 1;
}


int config_count_tokens(const char* s) {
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


int config_next_token(const char** s, char* buf, int bufsz) {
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


int config_keyword_is(const char* s, const char* kw) {
  char buf[32];
  const char* p = s;
  if (config_next_token(&p, buf, (int)sizeof(buf)) <= 0 || !config_is_blank(p)) {
    return 0;
  }
  return strcmp(buf, kw) == 0;
}


int config_parse_list(ConfigError* err, const char* plugin, const char* key, const char* s,
                      int n, mjtNum* out) {
  char buf[128];
  const char* p = s;
  for (int i = 0; i < n; i++) {
    int len = config_next_token(&p, buf, (int)sizeof(buf));
    if (len <= 0 || !config_parse_number(buf, out + i)) {
      config_fail(err, "%s: config attribute '%s' = '%s': entry %d is not a finite number",
                  plugin, key, s, i + 1);
      return 0;
    }
  }
  return 1;
}


size_t config_align(size_t bytes) {
  return (bytes + sizeof(mjtNum) - 1) / sizeof(mjtNum) * sizeof(mjtNum);
}


//---------------------------------- configuration block -------------------------------------------

ConfigBlock* config_block_alloc(ConfigError* err, const char* plugin, const mjModel* m,
                                int instance, size_t size) {
  ConfigBlock* b = (ConfigBlock*)mju_malloc(size);
  if (!b) {
    config_fail(err, "%s: out of memory", plugin);
    return NULL;
  }
  memset(b, 0, size);
  b->size = size;
  b->model = m;
  b->attr = m->plugin_attr + m->plugin_attradr[instance];
  return b;
}


int config_block_init(const mjModel* m, mjData* d, int instance, ConfigParser parse) {
  ConfigError err = {{0}};
  ConfigBlock* b = parse(&err, m, instance);
  if (!b) {
    // a warning, not mju_error: MuJoCo then fails the compile (or mj_makeData) with this
    // message instead of ending the process
    mju_warning("%s (plugin instance '%s')", err.msg, config_instance_name(m, instance));
    return -1;
  }
  d->plugin_data[instance] = (uintptr_t)b;
  return 0;
}


void config_block_destroy(mjData* d, int instance) {
  mju_free((void*)d->plugin_data[instance]);
  d->plugin_data[instance] = 0;
}


void config_block_copy(mjData* dest, const mjData* src, int instance, const char* plugin) {
  const ConfigBlock* s = (const ConfigBlock*)src->plugin_data[instance];
  ConfigBlock* old = (ConfigBlock*)dest->plugin_data[instance];
  if (s == old || !s) {
    return;
  }
  if (old && old->size == s->size) {
    memcpy(old, s, s->size);
    return;
  }
  ConfigBlock* c = (ConfigBlock*)mju_malloc(s->size);
  if (!c) {
    mju_error("%s: out of memory in copy", plugin);  // copy cannot report a failure
    return;
  }
  memcpy(c, s, s->size);
  mju_free(old);
  dest->plugin_data[instance] = (uintptr_t)c;
}


const ConfigBlock* config_block_get(const mjModel* m, mjData* d, int instance,
                                    ConfigParser parse) {
  ConfigBlock* b = (ConfigBlock*)d->plugin_data[instance];
  if (b && b->model == m && b->attr == m->plugin_attr + m->plugin_attradr[instance]) {
    return b;
  }
  ConfigError err = {{0}};
  ConfigBlock* fresh = parse(&err, m, instance);
  if (!fresh) {
    // compute cannot report a failure
    mju_error("%s (plugin instance '%s')", err.msg, config_instance_name(m, instance));
    return NULL;
  }
  mju_free(b);
  d->plugin_data[instance] = (uintptr_t)fresh;
  return fresh;
}
