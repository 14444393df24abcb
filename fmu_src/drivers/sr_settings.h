/* NAME=VALUE settings of a model's variables, parsed the same way by both C masters
   (sr_drive and sr_run) from the model's generated variable table. */
#ifndef SR_SETTINGS_H
#define SR_SETTINGS_H

#include <stddef.h>
#include "sr_variables.h"

typedef struct {
    const SR_Variable *variable;
    double value;              /* a Boolean as 0 or 1 */
} SR_Setting;

/* The variable of the model's table with this name, or NULL. */
const SR_Variable *sr_variable_named(const char *name);

/* 1 if text is a whole finite number (written to value), else 0. */
int sr_parse_number(const char *text, double *value);

/* NAME=VALUE, VALUE a finite number or, for a Boolean, true/false: 0, or -1 with
   the reason written to why. */
int sr_parse_setting(const char *text, SR_Setting *s, char *why, size_t why_size);

#endif
