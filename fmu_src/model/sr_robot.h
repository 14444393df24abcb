/* A robot behind the core (sr_hooks.h's hooks, in sr_robot.c): its continuous dynamics
   (sr_model.c) integrated over a Co-Simulation step by the embedded RODASP
   (sr_rosenbrock.c). What it keeps between calls besides the variable table's values,
   and what the core does around a step. */
#ifndef SR_ROBOT_H
#define SR_ROBOT_H

#include "sr_model.h"
#include "sr_rosenbrock.h"

typedef struct {
    double step_input[SR_NU];   /* inputs of the last DoStep: a change is a discontinuity */
    SR_SolverMemory solver;
    /* where the model holds (sr_robot.c): 1 while the points watched are in an excursion
       (warned once, at its first point), else 0; double: stable layout */
    double lifting_off;         /* normal_force < 0 */
    double slipping;            /* friction_ratio > mu > 0 (in contact) */
    /* the lift-off under way, for the warning at its end: its first point, the smallest
       normal force and the pull impulse so far; and the last point watched (watched = 1) */
    double lift_off_start, lift_off_min, lift_off_impulse;
    double watched, watched_time, watched_normal_force;
    SR_HeldFlags flags;         /* T_s_saturated, T_p_saturated as handed over */
} SR_ModelMemory;

/* Around sr_model_step (sr_hooks.h). Before: nothing, the solver evaluates what it
   needs at the start itself (an update there would cost an evaluation per step for
   nothing). After: dx and y at the end state, so that a step is taken only where it
   ends at a state the model can evaluate (else it is discarded and the master keeps
   the last good one), and the outputs a master gets next are ready. */
#define SR_MODEL_UPDATE_BEFORE_STEP 0
#define SR_MODEL_UPDATE_AFTER_STEP 1

#endif
