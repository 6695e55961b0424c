/*
 * The core's tables: parameters (cstsim_params.def), time-table signals
 * (cstsim_signals.def), output channels (cstsim_outputs.def) and derived
 * quantities (cstsim_derived.def), and the accessors that name them.
 * Nothing here depends on a model.
 */
#include "internal.h"

#include <string.h>

/* The words of each enumerated parameter, NULL-terminated (an empty list for
 * the others). */
#define CST_WORDS(...) {__VA_ARGS__, NULL}
#define CST_NO_WORDS {NULL}
#define CST_PARAM(id, name, unit, def, need, check, tune, words, desc) \
    static const char *const WORDS_##id[] = words;
#include "cstsim_params.def"
#undef CST_PARAM
#undef CST_WORDS
#undef CST_NO_WORDS

typedef struct param_info {
    const char *name, *unit, *desc;
    double def;
    int need, check, tunable;
    const char *const *words;
    int n_words;
} param_info;

static const param_info PARAMS[CST_NUM_PARAMS] = {
#define CST_PARAM(id, name, unit, def, need, check, tune, words, desc) \
    {name, unit, desc, def, need, check, tune, WORDS_##id,                 \
     (int)(sizeof WORDS_##id / sizeof WORDS_##id[0]) - 1},
#include "cstsim_params.def"
#undef CST_PARAM
};

typedef struct channel_info {
    const char *name, *unit, *desc;
} channel_info;

static const channel_info SIGNALS[CST_NUM_SIGNALS] = {
#define CST_SIGNAL(id, name, unit, desc) {name, unit, desc},
#include "cstsim_signals.def"
#undef CST_SIGNAL
};

static const channel_info OUTPUTS[CST_NUM_OUTPUTS] = {
#define CST_OUTPUT(id, name, unit, desc) {name, unit, desc},
#include "cstsim_outputs.def"
#undef CST_OUTPUT
};

static const channel_info DERIVED[CST_NUM_DERIVED] = {
#define CST_DERIVED(id, name, unit, desc) {name, unit, desc},
#include "cstsim_derived.def"
#undef CST_DERIVED
};

int cst_param_count(void) { return CST_NUM_PARAMS; }
int cst_signal_count(void) { return CST_NUM_SIGNALS; }
int cst_output_count(void) { return CST_NUM_OUTPUTS; }
int cst_derived_count(void) { return CST_NUM_DERIVED; }

#define IN_RANGE(i, n) ((i) >= 0 && (i) < (n))

const char *cst_param_name(int id) { return IN_RANGE(id, CST_NUM_PARAMS) ? PARAMS[id].name : NULL; }
const char *cst_param_unit(int id) { return IN_RANGE(id, CST_NUM_PARAMS) ? PARAMS[id].unit : NULL; }
const char *cst_param_description(int id)
{
    return IN_RANGE(id, CST_NUM_PARAMS) ? PARAMS[id].desc : NULL;
}
double cst_param_default(int id) { return IN_RANGE(id, CST_NUM_PARAMS) ? PARAMS[id].def : NAN; }
int cst_param_needed_by(int id) { return IN_RANGE(id, CST_NUM_PARAMS) ? PARAMS[id].need : 0; }
int cst_param_check(int id)
{
    if (!IN_RANGE(id, CST_NUM_PARAMS))
        return 0;
    return PARAMS[id].check == CST_CHECK_WORD ? CST_CHECK_ENUM(PARAMS[id].n_words) : PARAMS[id].check;
}

int cst_param_tunable(int id) { return IN_RANGE(id, CST_NUM_PARAMS) ? PARAMS[id].tunable : 0; }

int cst_param_word_count(int id) { return IN_RANGE(id, CST_NUM_PARAMS) ? PARAMS[id].n_words : 0; }

const char *cst_param_word(int id, int k)
{
    return IN_RANGE(id, CST_NUM_PARAMS) && IN_RANGE(k, PARAMS[id].n_words) ? PARAMS[id].words[k]
                                                                            : NULL;
}

int cst_param_word_code(int id, const char *word)
{
    for (int k = 0; word && k < cst_param_word_count(id); k++)
        if (strcmp(PARAMS[id].words[k], word) == 0)
            return k;
    return -1;
}

int cst_param_index(const char *name)
{
    if (!name)
        return -1;
    for (int i = 0; i < CST_NUM_PARAMS; i++)
        if (strcmp(PARAMS[i].name, name) == 0)
            return i;
    return -1;
}

const char *cst_signal_name(int id) { return IN_RANGE(id, CST_NUM_SIGNALS) ? SIGNALS[id].name : NULL; }
const char *cst_signal_unit(int id) { return IN_RANGE(id, CST_NUM_SIGNALS) ? SIGNALS[id].unit : NULL; }
const char *cst_output_name(int id) { return IN_RANGE(id, CST_NUM_OUTPUTS) ? OUTPUTS[id].name : NULL; }
const char *cst_output_unit(int id) { return IN_RANGE(id, CST_NUM_OUTPUTS) ? OUTPUTS[id].unit : NULL; }
const char *cst_output_description(int id)
{
    return IN_RANGE(id, CST_NUM_OUTPUTS) ? OUTPUTS[id].desc : NULL;
}

const char *cst_derived_name(int id) { return IN_RANGE(id, CST_NUM_DERIVED) ? DERIVED[id].name : NULL; }
const char *cst_derived_unit(int id) { return IN_RANGE(id, CST_NUM_DERIVED) ? DERIVED[id].unit : NULL; }
const char *cst_derived_description(int id)
{
    return IN_RANGE(id, CST_NUM_DERIVED) ? DERIVED[id].desc : NULL;
}
