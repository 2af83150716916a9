// config.h - what both finrocket plugins share: parsing of config attributes, and the
// per-mjData configuration block (allocation, init, copy, destroy, look-up by model).
//
// A plugin keeps its parsed configuration (a pure function of the model) in one heap block,
// d->plugin_data[instance], whose first member is a ConfigBlock. Arrays of variable length
// trail the struct and are addressed by offsets from its start, so a byte copy of the block is
// a complete copy.

#ifndef FINROCKET_PLUGINS_CONFIG_H_
#define FINROCKET_PLUGINS_CONFIG_H_

#include <stddef.h>

#include <mujoco/mujoco.h>

// reason of a failed configuration parse, for the message
typedef struct {
  char msg[600];
} ConfigError;

// format the reason of a failure into err
void config_fail(ConfigError* err, const char* fmt, ...) mjPRINTFLIKE(2, 3);

// name of a plugin instance, for messages
const char* config_instance_name(const mjModel* m, int instance);

// 1 if s is NULL or holds only whitespace
int config_is_blank(const char* s);

// raw config string of an attribute ("" if absent); NULL only for an unknown attribute name
const char* config_str(const mjModel* m, int instance, const char* key);

// parse one finite number that fills the whole string (surrounding whitespace allowed)
int config_parse_number(const char* s, mjtNum* out);

// required scalar attribute; on failure fill err and return 0
int config_required_number(ConfigError* err, const mjModel* m, int instance,
                           const char* plugin, const char* key, mjtNum* out);

// number of whitespace-separated tokens in s
int config_count_tokens(const char* s);

// copy the next whitespace-separated token of *s into buf (size bufsz), advance *s;
// return the token's length, 0 if no token is left, -1 if the token does not fit
int config_next_token(const char** s, char* buf, int bufsz);

// 1 if s, without surrounding whitespace, equals kw
int config_keyword_is(const char* s, const char* kw);

// parse a list of exactly n numbers into out; on failure fill err and return 0
int config_parse_list(ConfigError* err, const char* plugin, const char* key, const char* s,
                      int n, mjtNum* out);

// bytes rounded up to a whole number of mjtNum (offsets of trailing arrays)
size_t config_align(size_t bytes);


//---------------------------------- configuration block -------------------------------------------

// first member of every plugin's configuration struct
typedef struct {
  size_t size;              // bytes of the allocation (struct + trailing arrays)
  const mjModel* model;     // model the configuration was parsed from
  const char* attr;         // that model's config string of the instance (identity check only)
} ConfigBlock;

// parses an instance's configuration; NULL (reason in err) on failure
typedef ConfigBlock* (*ConfigParser)(ConfigError* err, const mjModel* m, int instance);

// zeroed block of size bytes for the instance of model m; NULL (reason in err) if out of memory
ConfigBlock* config_block_alloc(ConfigError* err, const char* plugin, const mjModel* m,
                                int instance, size_t size);

// plugin init: parse into d->plugin_data[instance]; on a bad configuration warn with the
// reason and return -1, so that MuJoCo refuses the model (or the mjData) with that message
int config_block_init(const mjModel* m, mjData* d, int instance, ConfigParser parse);

// plugin destroy
void config_block_destroy(mjData* d, int instance);

// plugin copy: dest's block becomes a copy of src's
void config_block_copy(mjData* dest, const mjData* src, int instance, const char* plugin);

// the block for model m: d's own, or parsed again if d is used with another model than the one
// its block was parsed from (mujoco.rollout or Batch.set_models with several models), once per
// switch. A model that passed init parses again, so the failure (mju_error, then NULL) is
// out of memory only.
const ConfigBlock* config_block_get(const mjModel* m, mjData* d, int instance,
                                    ConfigParser parse);

#endif  // FINROCKET_PLUGINS_CONFIG_H_
