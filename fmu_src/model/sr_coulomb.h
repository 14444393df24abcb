/* A robot on the Coulomb floor behind the core (sr_hooks.h's hooks, in sr_coulomb.c): the
   floor's law (sr_floor.c) over the robot's dynamics (sr_model.c), integrated over a
   Co-Simulation step by the embedded RODASP (sr_rosenbrock.c) with each event located inside
   the step; Model Exchange's importer locates them from the event indicators. What it keeps
   between calls besides the variable table's values, and what the core does around a step. */
#ifndef SR_COULOMB_H
#define SR_COULOMB_H

#include "sr_floor.h"
#include "sr_rosenbrock.h"

typedef struct {
    double step_input[SR_NU];   /* inputs of the last DoStep: a change is a discontinuity */
    SR_SolverMemory solver;
    SR_Contact contact;         /* the mode, a discrete state */
    double impact_loss;         /* [J] what the landings have dissipated so far */
    double n_events;            /* the switches so far (double: stable layout) */
    SR_HeldFlags flags;         /* T_s_saturated, T_p_saturated as handed over */
} SR_ModelMemory;

/* Around sr_model_step, as the rolling robots (sr_robot.h): nothing before, dx and y at the
   end state after. */
#define SR_MODEL_UPDATE_BEFORE_STEP 0
#define SR_MODEL_UPDATE_AFTER_STEP 1

#endif
