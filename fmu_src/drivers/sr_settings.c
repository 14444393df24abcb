#if defined(__MINGW32__) && !defined(__USE_MINGW_ANSI_STDIO)
#define __USE_MINGW_ANSI_STDIO 1
#endif
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include "sr_settings.h"

const SR_Variable *sr_variable_named(const char *name)
{
    for (size_t i = 0; i < SR_VARIABLE_COUNT; i++) {
        if (strcmp(SR_VARIABLES[i].name, name) == 0) return &SR_VARIABLES[i];
    }
    return NULL;
}

int sr_parse_number(const char *text, double *value)
{
    char *end;
    *value = strtod(text, &end);
    return end != text && *end == '\0' && isfinite(*value);
}

int sr_parse_setting(const char *text, SR_Setting *s, char *why, size_t why_size)
{
    char name[64];
    const char *eq = strchr(text, '=');
    if (!eq || (size_t)(eq - text) >= sizeof(name)) {
        snprintf(why, why_size, "\"%s\": expected NAME=VALUE", text);
        return -1;
    }
    memcpy(name, text, (size_t)(eq - text));
    name[eq - text] = '\0';
    s->variable = sr_variable_named(name);
    if (!s->variable) {
        snprintf(why, why_size, "unknown variable \"%s\"", name);
        return -1;
    }
    const char *v = eq + 1;
    if (s->variable->type == SR_BOOLEAN && (strcmp(v, "true") == 0 || strcmp(v, "false") == 0)) {
        s->value = strcmp(v, "true") == 0;
        return 0;
    }
    if (!sr_parse_number(v, &s->value)) {
        snprintf(why, why_size, "%s = \"%s\": expected a finite number", name, v);
        return -1;
    }
    return 0;
}
