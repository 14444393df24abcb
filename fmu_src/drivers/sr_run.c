/* sr_run: the smallest portable FMI 3.0 Co-Simulation master, ISO C99 plus
   the loader of fmi3_import.c (LoadLibrary on Windows, dlopen elsewhere). It
   is cross-built with each binary, so that the win64 DLL runs under wine and
   the aarch64 .so under qemu-user, and the results compare with x86_64:

     sr_run BINARY [--step H] [--stop T] [--set NAME=VALUE]... [--at T:NAME=VALUE]...

   (the options of sr_drive, from engines/native.py's scenario_args). It
   prints a CSV on stdout: time and every Float64 output after each
   communication step, each value with 17 significant digits (exact round
   trip). Exit status 0, 2 on bad usage or an FMU error. */
#if defined(__MINGW32__) && !defined(__USE_MINGW_ANSI_STDIO)
#define __USE_MINGW_ANSI_STDIO 1
#endif
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include "fmi3_import.h"
#include "sr_settings.h"
#include "sr_variables.h"

#define MAX_SETTINGS 64
#define MAX_OUTPUTS 64

typedef struct {
    SR_Setting set;
    double time;     /* for a switch */
} Setting;

static int parse_setting(const char *text, Setting *s)
{
    char why[160];
    if (sr_parse_setting(text, &s->set, why, sizeof(why)) == 0) return 0;
    fprintf(stderr, "sr_run: %s\n", why);
    return -1;
}

static void on_log(fmi3InstanceEnvironment env, fmi3Status status, fmi3String category,
                   fmi3String message)
{
    (void)env;
    if (status != fmi3OK) fprintf(stderr, "FMU [%s] status %d: %s\n", category, (int)status, message);
}

static fmi3Status set_value(const SR_Fmi3Api *api, fmi3Instance inst, const Setting *s)
{
    const SR_Variable *v = s->set.variable;
    if (v->type == SR_BOOLEAN) {
        const fmi3Boolean b = s->set.value != 0.0;
        return api->set_boolean(inst, &v->vr, 1, &b, 1);
    }
    return api->set_float64(inst, &v->vr, 1, &s->set.value, 1);
}

static int usage(const char *why)
{
    fprintf(stderr, "sr_run: %s\nusage: sr_run BINARY [--step H] [--stop T] [--set NAME=VALUE]... "
                    "[--at T:NAME=VALUE]...\n", why);
    return 2;
}

int main(int argc, char **argv)
{
    static Setting settings[MAX_SETTINGS], switches[MAX_SETTINGS];
    int n_settings = 0, n_switches = 0;
    double step = 0.01, stop = 1.0;
    if (argc < 2) return usage("no binary");
    for (int i = 2; i < argc; i += 2) {
        const char *a = argv[i], *v = i + 1 < argc ? argv[i + 1] : NULL;
        if (!v) return usage("an option without its value");
        if (strcmp(a, "--step") == 0 || strcmp(a, "--stop") == 0) {
            double x;
            if (!sr_parse_number(v, &x) || !(x > 0.0)) return usage("--step and --stop take a number > 0");
            *(a[4] == 'e' ? &step : &stop) = x;
        } else if (strcmp(a, "--set") == 0) {
            if (n_settings == MAX_SETTINGS || parse_setting(v, &settings[n_settings++])) return usage(v);
        } else if (strcmp(a, "--at") == 0) {
            char when[64];
            const char *colon = strchr(v, ':');
            if (!colon || (size_t)(colon - v) >= sizeof(when) || n_switches == MAX_SETTINGS) return usage(v);
            memcpy(when, v, (size_t)(colon - v));
            when[colon - v] = '\0';
            Setting *sw = &switches[n_switches++];
            if (parse_setting(colon + 1, sw) || !sr_parse_number(when, &sw->time)) return usage(v);
            if (n_switches > 1 && sw->time < switches[n_switches - 2].time) return usage("--at out of order");
        } else {
            return usage(a);
        }
    }
    const SR_Variable *outputs[MAX_OUTPUTS];
    fmi3ValueReference vrs[MAX_OUTPUTS];
    int n_out = 0;
    for (size_t i = 0; i < SR_VARIABLE_COUNT && n_out < MAX_OUTPUTS; i++) {
        if (SR_VARIABLES[i].causality == SR_CAUSALITY_OUTPUT && SR_VARIABLES[i].type == SR_FLOAT64) {
            outputs[n_out] = &SR_VARIABLES[i];
            vrs[n_out++] = SR_VARIABLES[i].vr;
        }
    }

    SR_Fmi3Api api;
    char error[512];
    if (sr_fmi3_load(argv[1], &api, error, sizeof(error))) { fprintf(stderr, "sr_run: %s\n", error); return 2; }
    fmi3Instance inst = api.instantiate_co_simulation("sr_run", SR_INSTANTIATION_TOKEN, NULL, fmi3False,
                                                      fmi3False, fmi3False, fmi3False, NULL, 0, NULL,
                                                      on_log, NULL);
    int status = inst ? 0 : 2;
    for (int i = 0; i < n_settings && !status; i++) status = set_value(&api, inst, &settings[i]) > fmi3Warning ? 2 : 0;
    if (!status && api.enter_initialization_mode(inst, fmi3False, 0.0, 0.0, fmi3False, 0.0) > fmi3Warning) status = 2;
    if (!status && api.exit_initialization_mode(inst) > fmi3Warning) status = 2;
    printf("time");
    for (int j = 0; j < n_out; j++) printf(",%s", outputs[j]->name);
    printf("\n");
    const long n = (long)floor(stop / step + 0.5);
    int next = 0;
    double values[MAX_OUTPUTS];
    for (long k = 0; k <= n && !status; k++) {
        const double t = (double)k * step;   /* from the step count: no drift of the grid */
        if (api.get_float64(inst, vrs, (size_t)n_out, values, (size_t)n_out) > fmi3Warning) { status = 2; break; }
        printf("%.17g", t);
        for (int j = 0; j < n_out; j++) printf(",%.17g", values[j]);
        printf("\n");
        if (k == n) break;
        while (next < n_switches && switches[next].time <= t + 1e-9 * step) {
            if (set_value(&api, inst, &switches[next++]) > fmi3Warning) status = 2;
        }
        fmi3Boolean event = fmi3False, terminate = fmi3False, early = fmi3False;
        fmi3Float64 last = 0.0;
        if (!status && api.do_step(inst, t, step, fmi3True, &event, &terminate, &early, &last) > fmi3Warning)
            status = 2;
    }
    if (!status && api.terminate(inst) > fmi3Warning) status = 2;
    if (inst) api.free_instance(inst);
    sr_fmi3_unload(&api);
    if (status) fprintf(stderr, "sr_run: the FMU failed\n");
    return status;
}
