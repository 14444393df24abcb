/* RODASP: a 6-stage, order 4(3), L-stable, stiffly accurate Rosenbrock
   method (Hairer & Wanner, Solving ODEs II, sec. IV.7, with Steinebach's
   coefficients) with error-controlled step size. Linearly implicit: one LU
   of W = I/(gamma h) - J per step and no Newton iteration, so the stiff
   servo loops (eigenvalues near -3800 and -900 1/s at the defaults) cost no
   tiny steps: on the turning manoeuvre at rtol 1e-6 the natural step is
   about 35 ms. Works on fixed-size arrays: no allocation. */
#ifndef SR_ROSENBROCK_H
#define SR_ROSENBROCK_H

#include "sr_model.h"

typedef SR_ModelStatus (*SR_RhsFn)(void *ctx, const double x[SR_NX], double dx[SR_NX]);
/* J: settings->n x settings->n, row-major (stride n): the Jacobian of the first n states. */
typedef SR_ModelStatus (*SR_JacFn)(void *ctx, const double x[SR_NX], double J[SR_NX * SR_NX]);
/* Told of each point the solution passes through that the solver has evaluated: the start
   of the span and the end of each accepted step but the last (the caller has the end
   point), t from the start of the span, dx = rhs(x). It cannot change the solution; it
   returns 0 to go on, else the integration stops there (SR_SOLVER_STOPPED: an event). */
typedef int (*SR_ObserveFn)(void *ctx, double t, const double x[SR_NX], const double dx[SR_NX]);

typedef struct {
    int n;              /* the first n states move (<= SR_NX); the rest stay as they are */
    double rtol;
    double atol[SR_NX];
    long max_steps;     /* bound on the work of one call */
    double h_min;       /* below this step size the call fails */
} SR_SolverSettings;

/* The settings of a Co-Simulation step from start_time: the importer's tolerance (0 where it
   defined none) unless the parameter rtol was set (rtol_given), else rtol (docs/solver.md);
   atol = rtol on every state; h_min 1e-14 of the time; every state moves (n = SR_NX). */
void sr_solver_settings(double importer_tolerance, int rtol_given, double rtol, double start_time,
                        long max_steps, SR_SolverSettings *settings);

/* The solver's memory between calls: part of the FMU state. */
typedef struct {
    double h;                 /* step size to try next; 0 = choose */
    double n_steps, n_rejected, n_rhs, n_jac;   /* counters (double: stable layout) */
} SR_SolverMemory;

typedef enum {
    SR_SOLVER_OK = 0,
    SR_SOLVER_MAX_STEPS,        /* max_steps taken before reaching the end */
    SR_SOLVER_STEP_TOO_SMALL,   /* the error test kept failing down to h_min */
    SR_SOLVER_MODEL_FAILURE,    /* the model could not be evaluated (singular/non-finite) */
    SR_SOLVER_STOPPED           /* observe stopped it at an accepted point */
} SR_SolverStatus;

/* Integrate the autonomous x' = rhs(x) over [0, span]. x is updated only on
   SR_SOLVER_OK (x at span) and SR_SOLVER_STOPPED (x at *t_reached, where observe
   stopped it); on failure it is left as given. *model_status reports the last model
   failure met, if any. observe: NULL, or told of the points above. t_reached: NULL, or
   where x is on return. */
SR_SolverStatus sr_rosenbrock_integrate(SR_RhsFn rhs, SR_JacFn jac, SR_ObserveFn observe, void *ctx,
                                        double x[SR_NX], double span,
                                        const SR_SolverSettings *settings,
                                        SR_SolverMemory *memory,
                                        SR_ModelStatus *model_status, double *t_reached);

/* One step of size h from x, without error control, into x_out: the step
   sr_rosenbrock_integrate takes from x with that size, bit for bit (an event's location
   between two points it accepted). SR_SOLVER_OK or SR_SOLVER_MODEL_FAILURE. */
SR_SolverStatus sr_rosenbrock_step(SR_RhsFn rhs, SR_JacFn jac, void *ctx, const double x[SR_NX], double h,
                                   double x_out[SR_NX], const SR_SolverSettings *settings,
                                   SR_SolverMemory *memory, SR_ModelStatus *model_status);

#endif
