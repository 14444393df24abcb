/* The heading controller behind the core (sr_hooks.h's hooks, in sr_controller.c): a
   sampled static law from the robot's measured phi, theta, theta_dot, psi_dot and the
   heading reference phi_ref to the robot's servo references psi_dot_ref and beta_ref. */
#ifndef SR_CONTROLLER_H
#define SR_CONTROLLER_H

#include "sr_variables.h"
#include "sr_status.h"

/* The sample clock: samples are due at start + k sample_step, k = next, next + 1, ... */
typedef struct {
    double start;           /* the time of the first sample (the start time) */
    double next;            /* index k of the next sample instant */
    double n_samples;       /* samples taken (double: stable layout) */
    double warned_off_grid; /* 1 once a step has been warned of for holding a sample instant inside it */
} SR_ModelMemory;

/* Around sr_model_step (sr_hooks.h). Before: the outputs brought up to date, since
   the step takes the sample: the law at the inputs set at this communication point,
   if no Get has applied them yet. After: nothing, the outputs hold over the step;
   whether the law applies at the new time is for the next update, once the master
   has set that point's inputs (an update right after the step would apply the law
   to the inputs it is about to replace, and could discard a step over them). */
#define SR_MODEL_UPDATE_BEFORE_STEP 1
#define SR_MODEL_UPDATE_AFTER_STEP 0

/* y = the law at (p, in): SR_NONFINITE (y unchanged) where it is not a number. */
SR_ModelStatus sr_controller_law(const double p[SR_P_COUNT], const double in[SR_NU], double y[SR_NY]);

#endif
