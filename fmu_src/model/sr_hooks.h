/* The model behind the core, as the core drives it: the data the core hands
   it (SR_Data) and the hooks it implements (sr_robot.c for the robots,
   sr_controller.c for the heading controller). The core calls the hooks,
   never the reverse: this header declares none of the core's functions, and
   a model's sources include it and nothing of the core's, so whatever a hook
   needs the core passes in (dx and y brought up to date where the model asks
   for it, what logging wants) and whatever it has to say it hands back as
   text, which the core logs. The model is the variable table's: its header
   (SR_MODEL_HEADER, generated) defines SR_ModelMemory and what the core does
   around a step (SR_MODEL_UPDATE_BEFORE_STEP, SR_MODEL_UPDATE_AFTER_STEP). */
#ifndef SR_HOOKS_H
#define SR_HOOKS_H

#include <stddef.h>
#include "sr_status.h"
#include "sr_variables.h"
#include SR_MODEL_HEADER

/* Everything an FMU state saves: plain data without padding, copied with
   memcpy so that serialized bytes are fully defined. */
typedef struct {
    unsigned phase;
    int dirty;                  /* dx and y must be recomputed before use */
    double time;
    double tolerance;           /* the importer's relative tolerance (SetupExperiment, FMI 3
                                   EnterInitializationMode), 0 where it defined none */
    double parameter[SR_ARRAY_LENGTH(SR_P_COUNT)];
    double parameter_given[SR_ARRAY_LENGTH(SR_P_COUNT)];   /* 1 where the importer set it */
    double input[SR_ARRAY_LENGTH(SR_NU)];
    double x[SR_ARRAY_LENGTH(SR_NX)];
    double dx[SR_ARRAY_LENGTH(SR_NX)];   /* at (time, x, input), valid when !dirty */
    double y[SR_ARRAY_LENGTH(SR_NY)];    /* outputs, last good values */
    SR_ModelMemory memory;      /* the model's own, between calls */
} SR_Data;

/* What a hook hands back to warn of: what the model sees at a point of the
   trajectory (the robots: where the real robot would lift off or slip). The
   core hands it over empty and logs each text as a Warning (logStatusWarning)
   while the FMI call's status stays what it is; a hook with more to say than
   SR_MAX_WARNINGS texts counts the rest in dropped. */
#define SR_MAX_WARNINGS 4
typedef struct {
    int count;                  /* texts in text */
    int dropped;                /* warnings left out */
    char text[SR_MAX_WARNINGS][512];
} SR_Warnings;

/* What a step hands back for the core to log: why it failed, or a note on a
   step that succeeded, and what it warns of. A note is asked for only while
   debug logging is on, so that a run without it formats nothing. */
typedef struct {
    int note_wanted;            /* in: the core would log a note */
    SR_LogCategory category;    /* out: the note's category */
    char text[1024];            /* out: the reason or the note (the core hands it over empty) */
    SR_Warnings warnings;       /* out: of the step's own points (logged once the step is taken) */
} SR_StepReport;

/* dx and y at (time, parameters, inputs, x, memory); the core keeps d->dirty.
   On failure they keep their last values. */
SR_ModelStatus sr_model_update(SR_Data *d);
/* A run starts at d->time (ExitInitializationMode, before the first update): SR_OK, or why
   the start state cannot start a run (the core then stays in Initialization Mode). */
SR_ModelStatus sr_model_start(SR_Data *d);
/* Advance next from next->time by h (> 0, finite: checked) with the inputs
   held: 0 with next at next->time + h (and, where report->note_wanted, a
   note in report or none), else -1 with the reason in report->text (the core
   then drops next and logs a Discard that names the step). Around the call
   the core keeps next->dirty: before it, it brings next up to date where the
   model's header asks for it (SR_MODEL_UPDATE_BEFORE_STEP) and hands it over
   as it is otherwise; after it, it marks next dirty and, where the header
   asks for it (SR_MODEL_UPDATE_AFTER_STEP), brings it up to date at the end
   of the step, discarding a step whose end state cannot be evaluated. */
int sr_model_step(SR_Data *next, double h, SR_StepReport *report);
/* d, up to date, is a point of the trajectory the importer has accepted: the
   start state at ExitInitializationMode; Model Exchange: each
   EnterContinuousTimeMode, where integration restarts, and each
   CompletedIntegratorStep; Co-Simulation: the end of each step where the
   header asks for the update after it (the step's inner points are the
   step's to watch, into report->warnings). The model may keep in d->memory
   what it saw and hand back warnings. */
void sr_model_accepted(SR_Data *d, SR_Warnings *warnings);
/* The parameters against each other (each one's range is the table's): 0,
   else -1 with the reason in why. */
int sr_model_check(const double p[SR_ARRAY_LENGTH(SR_P_COUNT)], char *why, size_t size);
/* What a failed update or step means, in words; x: NULL where the state that
   failed is not known. */
void sr_model_explain(SR_ModelStatus st, const double p[SR_ARRAY_LENGTH(SR_P_COUNT)], const double *x,
                      char *text, size_t size);
/* One line on d once initialized (logEvents) and, at Terminate of a
   Co-Simulation instance, on what the run cost (logSolver). */
void sr_model_summary(const SR_Data *d, char *text, size_t size);
void sr_model_statistics(const SR_Data *d, char *text, size_t size);
#if SR_NZ > 0
/* Model Exchange's event update (FMI 2 NewDiscreteStates, FMI 3 UpdateDiscreteStates) at
   d, up to date: where an indicator (the outputs from SR_Y_INDICATORS on, which the update
   computes) has fallen to 0 or below, the model's switch, in one call (it needs no second
   iteration); *values_changed = 1 where it changed the continuous states (a landing's
   impulse). On failure d is as it was. */
SR_ModelStatus sr_model_event_update(SR_Data *d, int *values_changed);
#endif
#if SR_PROVIDES_DIRECTIONAL_DERIVATIVES
/* J = d dx/dx, Ju = d dx/d in, Yx = d y/dx, Yu = d y/d in, row-major, at
   (parameters, inputs, x): they need neither dx nor y up to date. */
SR_ModelStatus sr_model_jacobians(const SR_Data *d, double J[SR_NX * SR_NX], double Ju[SR_NX * SR_NU],
                                  double Yx[SR_NY * SR_NX], double Yu[SR_NY * SR_NU]);
#endif

#endif
