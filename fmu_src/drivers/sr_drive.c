/* sr_drive: a small FMI 3.0 Co-Simulation master in C, for the checks and
   timings that a Python master would distort or cannot do:

     sr_drive BINARY run     [scenario options] [--repeat N] [--record NAMES --out FILE] [--energy]
     sr_drive BINARY threads [scenario options] [--instances N] [--threads K]
     sr_drive BINARY cycles  [--count N]

   scenario options: --step H --stop T --set NAME=VALUE ... --at T:NAME=VALUE ...
   (--set: parameters and start values before initialization; --at: an input
   switch applied to the communication steps starting at or after T).
   The scenario comes from the command line so that validation/model/scenarios.py
   stays its only definition. Every command prints one JSON object on stdout
   and exits 0 when the FMU did what it must, 1 when a check failed, 2 on bad
   usage or an FMU error. */
#define _POSIX_C_SOURCE 200809L
#include <math.h>
#include <pthread.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include <unistd.h>
#include "fmi3_import.h"
#include "sr_settings.h"
#include "sr_variables.h"

#define MAX_SETTINGS 64
#define MAX_SWITCHES 64
#define MAX_RECORD 32

typedef SR_Setting Setting;

typedef struct {
    double time;
    Setting setting;
} Switch;

typedef struct {
    double step, stop;
    int repeat;
    Setting settings[MAX_SETTINGS];
    int n_settings;
    Switch switches[MAX_SWITCHES];
    int n_switches;
    const SR_Variable *record[MAX_RECORD];
    int n_record;
    const char *out_path;
    int check_energy;
    int instances, threads;
    long count;
} Options;

/* What the FMU told us through its logger. */
typedef struct {
    double steps, rejected, rhs, jacobians;
    int have_statistics;
} LogCapture;

typedef struct {
    const SR_Fmi3Api *api;
    fmi3Instance instance;
    LogCapture log;
    long k;              /* communication steps done */
    int next_switch;
} Sim;

/* ------------------------------------------------------------ utilities --- */

static double now_s(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

/* Resident memory not backed by files (heap, stacks): code pages that the
   system maps in lazily would otherwise look like growth. */
static long private_rss_kb(void)
{
    long total = 0, resident = 0, shared = 0;
    FILE *f = fopen("/proc/self/statm", "r");
    if (!f) return -1;
    const int n = fscanf(f, "%ld %ld %ld", &total, &resident, &shared);
    fclose(f);
    return n == 3 ? (resident - shared) * (sysconf(_SC_PAGESIZE) / 1024) : -1;
}

static void on_log(fmi3InstanceEnvironment env, fmi3Status status, fmi3String category,
                   fmi3String message)
{
    LogCapture *log = env;
    /* after the "fmi3Terminate: " that starts every message of the FMU */
    const char *statistics = strstr(message, "solver statistics: ");
    if (strcmp(category, "logSolver") == 0 && statistics &&
        sscanf(statistics, "solver statistics: %lf steps, %lf rejected, %lf rhs evaluations, %lf Jacobians",
               &log->steps, &log->rejected, &log->rhs, &log->jacobians) == 4) {
        log->have_statistics = 1;
        return;
    }
    if (status != fmi3OK) fprintf(stderr, "FMU [%s] status %d: %s\n", category, (int)status, message);
}

static int fail(const char *what, fmi3Status status)
{
    fprintf(stderr, "sr_drive: %s returned status %d\n", what, (int)status);
    return -1;
}

/* ---------------------------------------------------------- simulation --- */

static fmi3Status set_value(Sim *s, const SR_Variable *v, double value)
{
    if (v->type == SR_BOOLEAN) {
        const fmi3Boolean b = value != 0.0;
        return s->api->set_boolean(s->instance, &v->vr, 1, &b, 1);
    }
    return s->api->set_float64(s->instance, &v->vr, 1, &value, 1);
}

/* Instantiate, apply the settings (m_P scaled by m_P_scale, so that
   instances of one run can differ), initialize. */
/* A start that failed frees its instance: the drivers leak nothing either. */
static int sim_abandon(Sim *s, const char *what, fmi3Status status)
{
    s->api->free_instance(s->instance);
    s->instance = NULL;
    return fail(what, status);
}

static int sim_start(Sim *s, const SR_Fmi3Api *api, const Options *o, const char *name,
                     double m_P_scale)
{
    memset(s, 0, sizeof(*s));
    s->api = api;
    s->instance = api->instantiate_co_simulation(name, SR_INSTANTIATION_TOKEN, NULL, fmi3False,
                                                 fmi3False, fmi3False, fmi3False, NULL, 0, &s->log,
                                                 on_log, NULL);
    if (!s->instance) { fprintf(stderr, "sr_drive: fmi3InstantiateCoSimulation failed\n"); return -1; }
    fmi3Status st;
    for (int i = 0; i < o->n_settings; i++) {
        if ((st = set_value(s, o->settings[i].variable, o->settings[i].value)) > fmi3Warning)
            return sim_abandon(s, o->settings[i].variable->name, st);
    }
    if (m_P_scale != 1.0) {
        const SR_Variable *m_P = sr_variable_named("m_P");
        double base = m_P->start;
        for (int i = 0; i < o->n_settings; i++) {
            if (o->settings[i].variable == m_P) base = o->settings[i].value;
        }
        if ((st = set_value(s, m_P, base * m_P_scale)) > fmi3Warning) return sim_abandon(s, "m_P", st);
    }
    if ((st = api->enter_initialization_mode(s->instance, fmi3False, 0.0, 0.0, fmi3False, 0.0)) > fmi3Warning)
        return sim_abandon(s, "fmi3EnterInitializationMode", st);
    if ((st = api->exit_initialization_mode(s->instance)) > fmi3Warning)
        return sim_abandon(s, "fmi3ExitInitializationMode", st);
    return 0;
}

static int sim_step(Sim *s, const Options *o)
{
    /* t from the step count, not by summing steps: no drift of the grid */
    const double t = (double)s->k * o->step;
    while (s->next_switch < o->n_switches && o->switches[s->next_switch].time <= t + 1e-9 * o->step) {
        const Setting *set = &o->switches[s->next_switch].setting;
        const fmi3Status st = set_value(s, set->variable, set->value);
        if (st > fmi3Warning) return fail(set->variable->name, st);
        s->next_switch++;
    }
    fmi3Boolean event = fmi3False, terminate = fmi3False, early = fmi3False;
    fmi3Float64 last = 0.0;
    const fmi3Status st = s->api->do_step(s->instance, t, o->step, fmi3True, &event, &terminate,
                                          &early, &last);
    if (st > fmi3Warning) return fail("fmi3DoStep", st);
    s->k++;
    return 0;
}

/* The values of vars, Float64 as they are and Boolean as 0 and 1, in their order. */
static int sim_get(Sim *s, const SR_Variable *const vars[], int n, double out[])
{
    fmi3ValueReference vr[MAX_RECORD] = {0};
    int n_float = 0;
    for (int i = 0; i < n; i++) if (vars[i]->type == SR_FLOAT64) vr[n_float++] = vars[i]->vr;
    double floats[MAX_RECORD] = {0};
    fmi3Status st = s->api->get_float64(s->instance, vr, (size_t)n_float, floats, (size_t)n_float);
    if (st > fmi3Warning) return fail("fmi3GetFloat64", st);
    int n_bool = 0;
    for (int i = 0; i < n; i++) if (vars[i]->type == SR_BOOLEAN) vr[n_bool++] = vars[i]->vr;
    fmi3Boolean booleans[MAX_RECORD] = {0};
    if (n_bool) {
        st = s->api->get_boolean(s->instance, vr, (size_t)n_bool, booleans, (size_t)n_bool);
        if (st > fmi3Warning) return fail("fmi3GetBoolean", st);
    }
    for (int i = 0, f = 0, b = 0; i < n; i++) {
        out[i] = vars[i]->type == SR_FLOAT64 ? floats[f++] : (booleans[b++] ? 1.0 : 0.0);
    }
    return 0;
}

/* Terminate (with logSolver on, to receive the solver statistics) and free. */
static int sim_finish(Sim *s)
{
    const fmi3String categories[] = {"logSolver"};
    fmi3Status st = s->api->set_debug_logging(s->instance, fmi3True, 1, categories);
    if (st <= fmi3Warning) st = s->api->terminate(s->instance);
    s->api->free_instance(s->instance);
    s->instance = NULL;
    return st > fmi3Warning ? fail("fmi3Terminate", st) : 0;
}

static long step_count(const Options *o) { return lround(o->stop / o->step); }

/* ------------------------------------------------------------ commands --- */

static void print_doubles(const char *key, const double *v, int n)
{
    printf("\"%s\": [", key);
    for (int i = 0; i < n; i++) printf("%s%.9g", i ? ", " : "", v[i]);
    printf("]");
}

/* What one run of the scenario measured. */
typedef struct {
    double wall_s;
    double energy_start, energy_drift_max;
    double rss_kb[11];          /* at each tenth of the run */
    int n_rss;
    LogCapture log;
} RunResult;

/* One run: recorded into rows when recording, energy drift when asked.
   Returns 0, or -1 with the instance freed. */
static int run_once(const SR_Fmi3Api *api, const Options *o, const SR_Variable *energy,
                    double *rows, RunResult *res)
{
    const long n = step_count(o);
    const int n_rec = o->n_record;
    Sim s;
    memset(res, 0, sizeof(*res));
    const double t0 = now_s();
    if (sim_start(&s, api, o, "sr_drive", 1.0)) return -1;
    int failed = 0;
    if (n_rec) {
        rows[0] = 0.0;
        failed = sim_get(&s, o->record, n_rec, rows + 1);
    }
    if (!failed && o->check_energy) failed = sim_get(&s, &energy, 1, &res->energy_start);
    for (long k = 0; k < n && !failed; k++) {
        failed = sim_step(&s, o);
        if (!failed && n_rec) {
            double *row = rows + (size_t)(k + 1) * (size_t)(n_rec + 1);
            row[0] = (double)(k + 1) * o->step;
            failed = sim_get(&s, o->record, n_rec, row + 1);
        }
        if (!failed && o->check_energy) {
            double e;
            failed = sim_get(&s, &energy, 1, &e);
            const double drift = fabs(e - res->energy_start) / fabs(res->energy_start);
            if (!failed && drift > res->energy_drift_max) res->energy_drift_max = drift;
        }
        /* a leak per step would show as growth */
        if (res->n_rss < 11 && (k + 1) * 10 >= (long)res->n_rss * n) res->rss_kb[res->n_rss++] = (double)private_rss_kb();
    }
    if (sim_finish(&s) || failed) return -1;
    res->wall_s = now_s() - t0;
    res->log = s.log;
    return 0;
}

static int write_rows(const Options *o, const double *rows)
{
    FILE *f = fopen(o->out_path, "w");
    if (!f) { fprintf(stderr, "sr_drive: cannot write %s\n", o->out_path); return -1; }
    fprintf(f, "time");
    for (int j = 0; j < o->n_record; j++) fprintf(f, ",%s", o->record[j]->name);
    fprintf(f, "\n");
    for (long k = 0; k <= step_count(o); k++) {
        const double *row = rows + (size_t)k * (size_t)(o->n_record + 1);
        for (int j = 0; j <= o->n_record; j++) fprintf(f, j ? ",%.17g" : "%.17g", row[j]);
        fprintf(f, "\n");
    }
    fclose(f);
    return 0;
}

static int command_run(const SR_Fmi3Api *api, const Options *o)
{
    const long n = step_count(o);
    /* rows only when recording: a long run must not grow for its own sake */
    double *rows = o->n_record ? malloc((size_t)(n + 1) * (size_t)(o->n_record + 1) * sizeof(double)) : NULL;
    if (o->n_record && !rows) { fprintf(stderr, "sr_drive: out of memory for %ld rows\n", n + 1); return 2; }
    double wall[64];
    RunResult first, res;
    int status = 0;
    for (int r = 0; r < o->repeat && status == 0; r++) {
        if (run_once(api, o, sr_variable_named("energy"), rows, &res)) status = 2;
        if (r == 0) first = res;
        wall[r] = res.wall_s;
    }
    if (status == 0 && o->n_record && write_rows(o, rows)) status = 2;
    free(rows);
    if (status) return status;
    printf("{\"command\": \"run\", \"step\": %.9g, \"stop\": %.9g, \"communication_steps\": %ld, ",
           o->step, o->stop, n);
    print_doubles("wall_s", wall, o->repeat);
    printf(", \"solver\": {\"steps\": %.0f, \"rejected\": %.0f, \"rhs_evaluations\": %.0f, "
           "\"jacobians\": %.0f, \"reported\": %s}, ", res.log.steps, res.log.rejected, res.log.rhs,
           res.log.jacobians, res.log.have_statistics ? "true" : "false");
    if (o->check_energy)
        printf("\"energy_start_J\": %.17g, \"energy_drift_max\": %.6g, ", first.energy_start,
               first.energy_drift_max);
    print_doubles("private_rss_kb", first.rss_kb, first.n_rss);
    printf("}\n");
    return 0;
}

/* Several instances of one binary stepped from several threads must give
   the results of running them one at a time, bit for bit. */
typedef struct {
    const SR_Fmi3Api *api;
    const Options *o;
    const SR_Variable *const *states;   /* the SR_X_COUNT state variables, in state order */
    int first, stride;
    double (*final_state)[SR_X_COUNT];
    int failed;
} ThreadWork;

/* Steps instances first, first + stride, ... in lockstep, so that they
   interleave with each other and with the other threads' instances. */
static void *thread_main(void *arg)
{
    ThreadWork *w = arg;
    Sim sims[256];
    int started = 0;
    for (int i = w->first; i < w->o->instances && !w->failed; i += w->stride) {
        char name[32];
        snprintf(name, sizeof(name), "instance%d", i);
        if (sim_start(&sims[started], w->api, w->o, name, 1.0 + 0.005 * i)) w->failed = 1;
        else started++;
    }
    const long n = step_count(w->o);
    for (long k = 0; k < n && !w->failed; k++) {
        for (int j = 0; j < started && !w->failed; j++) w->failed = sim_step(&sims[j], w->o) != 0;
    }
    for (int j = 0, i = w->first; j < started; j++, i += w->stride) {
        if (!w->failed && sim_get(&sims[j], w->states, SR_X_COUNT, w->final_state[i])) w->failed = 1;
        if (sim_finish(&sims[j])) w->failed = 1;
    }
    return NULL;
}

static int command_threads(const SR_Fmi3Api *api, const Options *o)
{
    if (o->instances < 1 || o->instances > 256 || o->threads < 1 || o->threads > o->instances) {
        fprintf(stderr, "sr_drive: --instances %d --threads %d: expected 1 <= threads <= instances <= 256\n",
                o->instances, o->threads);
        return 2;
    }
    const SR_Variable *states[SR_X_COUNT];
    for (size_t v = 0; v < SR_VARIABLE_COUNT; v++) {
        if (SR_VARIABLES[v].slot == SR_SLOT_STATE) states[SR_VARIABLES[v].index] = &SR_VARIABLES[v];
    }
    double (*alone)[SR_X_COUNT] = calloc((size_t)o->instances, sizeof(*alone));
    double (*together)[SR_X_COUNT] = calloc((size_t)o->instances, sizeof(*together));
    ThreadWork work[256];
    pthread_t tid[256];
    int status = 0;
    if (!alone || !together) { fprintf(stderr, "sr_drive: out of memory\n"); status = 2; goto done; }
    const double t0 = now_s();
    ThreadWork one = {api, o, states, 0, 1, alone, 0};
    thread_main(&one);
    const double t_alone = now_s() - t0;
    const double t1 = now_s();
    for (int j = 0; j < o->threads; j++) {
        ThreadWork w = {api, o, states, j, o->threads, together, 0};
        work[j] = w;
        if (pthread_create(&tid[j], NULL, thread_main, &work[j]) != 0) {
            fprintf(stderr, "sr_drive: cannot start thread %d\n", j);
            for (int i = 0; i < j; i++) pthread_join(tid[i], NULL);
            status = 2;
            goto done;
        }
    }
    int failed = one.failed;
    for (int j = 0; j < o->threads; j++) {
        pthread_join(tid[j], NULL);
        failed |= work[j].failed;
    }
    const double t_together = now_s() - t1;
    if (failed) { status = 2; goto done; }
    int differing = 0;
    for (int i = 0; i < o->instances; i++) differing += memcmp(alone[i], together[i], sizeof(alone[i])) != 0;
    /* distinct parameters must give distinct results, or the comparison proves nothing */
    const int distinct = o->instances < 2 || memcmp(alone[0], alone[o->instances - 1], sizeof(alone[0])) != 0;
    printf("{\"command\": \"threads\", \"instances\": %d, \"threads\": %d, \"stop\": %.9g, "
           "\"identical\": %s, \"differing_instances\": %d, \"instances_distinct\": %s, "
           "\"wall_s_one_thread\": %.6g, \"wall_s_threads\": %.6g}\n",
           o->instances, o->threads, o->stop, differing ? "false" : "true", differing,
           distinct ? "true" : "false", t_alone, t_together);
    status = (differing || !distinct) ? 1 : 0;
done:
    free(alone);
    free(together);
    return status;
}

static int command_cycles(const SR_Fmi3Api *api, const Options *o)
{
    /* memory after the first tenth: later growth would be a leak per cycle */
    const long warmup = o->count >= 10 ? o->count / 10 : o->count;
    long rss_warm = -1;
    const double t0 = now_s();
    for (long c = 0; c < o->count; c++) {
        Sim s;
        if (sim_start(&s, api, o, "cycle", 1.0)) return 2;
        const int failed = sim_step(&s, o);
        if (sim_finish(&s) || failed) return 2;
        if (c + 1 == warmup) rss_warm = private_rss_kb();
    }
    const long rss_end = private_rss_kb();
    printf("{\"command\": \"cycles\", \"count\": %ld, \"wall_s\": %.6g, \"private_rss_kb_after_%ld\": %ld, "
           "\"private_rss_kb_end\": %ld, \"private_rss_growth_kb\": %ld}\n",
           o->count, now_s() - t0, warmup, rss_warm, rss_end, rss_end - rss_warm);
    return 0;
}

/* --------------------------------------------------------- command line --- */

static int usage(const char *why)
{
    fprintf(stderr,
            "sr_drive: %s\n"
            "usage: sr_drive BINARY run|threads|cycles [--step H] [--stop T] [--set NAME=VALUE]...\n"
            "       [--at T:NAME=VALUE]... [--repeat N] [--record NAME,NAME,... --out FILE] [--energy]\n"
            "       [--instances N] [--threads K] [--count N]\n", why);
    return 2;
}

static int parse_setting(const char *text, Setting *s)
{
    char why[160];
    if (sr_parse_setting(text, s, why, sizeof(why)) == 0) return 0;
    fprintf(stderr, "sr_drive: %s\n", why);
    return -1;
}

static int parse(int argc, char **argv, Options *o)
{
    memset(o, 0, sizeof(*o));
    o->step = 0.01;
    o->stop = 1.0;
    o->repeat = 1;
    o->instances = 64;
    o->threads = 8;
    o->count = 10000;
    for (int i = 3; i < argc; i++) {
        const char *a = argv[i];
        const char *v = i + 1 < argc ? argv[i + 1] : NULL;
        if (strcmp(a, "--energy") == 0) { o->check_energy = 1; continue; }
        if (!v) return usage("an option lacks its value");
        i++;
        double x;
        if (strcmp(a, "--step") == 0 || strcmp(a, "--stop") == 0) {
            if (!sr_parse_number(v, &x) || !(x > 0.0)) return usage("--step and --stop take a number > 0");
            if (strcmp(a, "--step") == 0) o->step = x;
            else o->stop = x;
        } else if (strcmp(a, "--repeat") == 0) {
            o->repeat = atoi(v);
            if (o->repeat < 1 || o->repeat > 64) return usage("--repeat takes 1 to 64");
        } else if (strcmp(a, "--instances") == 0) {
            o->instances = atoi(v);
        } else if (strcmp(a, "--threads") == 0) {
            o->threads = atoi(v);
        } else if (strcmp(a, "--count") == 0) {
            o->count = atol(v);
            if (o->count < 1) return usage("--count takes a number >= 1");
        } else if (strcmp(a, "--set") == 0) {
            if (o->n_settings == MAX_SETTINGS) return usage("too many --set");
            if (parse_setting(v, &o->settings[o->n_settings++])) return 2;
        } else if (strcmp(a, "--at") == 0) {
            const char *colon = strchr(v, ':');
            char when[64];
            if (!colon || (size_t)(colon - v) >= sizeof(when)) return usage("--at takes T:NAME=VALUE");
            memcpy(when, v, (size_t)(colon - v));
            when[colon - v] = '\0';
            if (o->n_switches == MAX_SWITCHES) return usage("too many --at");
            Switch *sw = &o->switches[o->n_switches];
            if (!sr_parse_number(when, &sw->time) || sw->time < 0.0) return usage("--at T: T must be a number >= 0");
            if (o->n_switches && sw->time < o->switches[o->n_switches - 1].time)
                return usage("--at switches must be given in time order");
            if (parse_setting(colon + 1, &sw->setting)) return 2;
            o->n_switches++;
        } else if (strcmp(a, "--record") == 0) {
            char names[1024];
            snprintf(names, sizeof(names), "%s", v);
            for (char *tok = strtok(names, ","); tok; tok = strtok(NULL, ",")) {
                if (o->n_record == MAX_RECORD) return usage("too many --record names");
                const SR_Variable *var = sr_variable_named(tok);
                if (!var) {
                    fprintf(stderr, "sr_drive: --record: \"%s\" is not a variable of the model\n", tok);
                    return 2;
                }
                o->record[o->n_record++] = var;
            }
        } else if (strcmp(a, "--out") == 0) {
            o->out_path = v;
        } else {
            fprintf(stderr, "sr_drive: unknown option %s\n", a);
            return 2;
        }
    }
    if (!o->n_record != !o->out_path) return usage("--record NAMES and --out FILE go together");
    return 0;
}

int main(int argc, char **argv)
{
    if (argc < 3) return usage("expected a binary and a command");
    Options o;
    const int parsed = parse(argc, argv, &o);
    if (parsed) return parsed;
    SR_Fmi3Api api;
    char error[512];
    if (sr_fmi3_load(argv[1], &api, error, sizeof(error))) {
        fprintf(stderr, "sr_drive: %s\n", error);
        return 2;
    }
    int status;
    if (strcmp(argv[2], "run") == 0) status = command_run(&api, &o);
    else if (strcmp(argv[2], "threads") == 0) status = command_threads(&api, &o);
    else if (strcmp(argv[2], "cycles") == 0) status = command_cycles(&api, &o);
    else status = usage("unknown command");
    sr_fmi3_unload(&api);
    return status;
}
