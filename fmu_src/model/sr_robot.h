/* A robot behind the core (sr_core.h's hooks, in sr_robot.c): its continuous dynamics
   (sr_model.c) integrated over a Co-Simulation step by the embedded RODASP
   (sr_rosenbrock.c). What it keeps between calls besides the variable table's values. */
#ifndef SR_ROBOT_H
#define SR_ROBOT_H

#include "sr_model.h"
#include "sr_rosenbrock.h"

typedef struct {
    double step_input[SR_NU];   /* inputs of the last DoStep: a change is a discontinuity */
    SR_SolverMemory solver;
} SR_ModelMemory;

#endif
