/* The Coulomb floor: the hull on a rigid, flat floor that pushes but never pulls, with
   Coulomb friction mu and plastic landings (docs/model.md#the-coulomb-floor). The law of
   validation/model/floor.py, in C, over the same generated equations: the robot with its hull
   centre free,

       M_c(q) v_dot = f_c(q, u) + B (T_s, T_p) + J(q)^T F,     v = (X_dot, Y_dot, Z_dot, u),

   F = (F_x, N, F_z) the floor's force at the contact point and J v = (slip_x, Y_dot, slip_z)
   that point's velocity. The state carries the slip and Y_dot, so that rolling (both 0) is the
   paper's model exactly: in that mode the rolling model's own dynamics (sr_model.c) give the
   accelerations. Pure functions of (parameters, inputs, state, contact); no FMI here. */
#ifndef SR_FLOOR_H
#define SR_FLOOR_H

#include "sr_model.h"

/* the modes, as the output contact_mode gives them */
enum { SR_ROLLING = 0, SR_SLIDING = 1, SR_FLIGHT = 2 };

/* [m/s] the slip below which a slide's friction keeps to the direction the slide began in:
   far below any slip that matters, far above the solvers' rounding (floor.py's SLIP_SCALE) */
#define SR_SLIP_SCALE 1e-7
/* A slide whose slip, where it stops along the slide's direction, is slower than SR_STICK_SPEED
   [m/s], or that its friction would stop within SR_STICK_TIME [s], sticks; else the slip has
   turned and the slide goes on along it (floor.py's STICK_SPEED, STICK_TIME) */
#define SR_STICK_SPEED 1e-7
#define SR_STICK_TIME 4e-5
/* [s] a slide's stop indicator is its slip along the slide's first direction this long from now
   (floor.py's STICK_LEAD) */
#define SR_STICK_LEAD (0.5 * SR_STICK_TIME)
/* The indicators' offsets, so that each is strictly positive when its mode begins (an
   importer would see a zero at the start of a mode as a crossing): touchdown at
   Y = R_s - 1e-12 m, a slide's stop 1e-12 m/s past its indicator's zero. */
#define SR_TOUCHDOWN_MARGIN 1e-12
#define SR_STICK_MARGIN 1e-12

/* The contact's discrete state: part of the FMU state (double: stable layout). */
typedef struct {
    double mode;        /* SR_ROLLING, SR_SLIDING or SR_FLIGHT */
    double anchor[2];   /* sliding: the slip's direction (x, z) when the slide began */
} SR_Contact;

/* Everything one evaluation of the floor's dynamics gives besides dx. */
typedef struct {
    SR_Eval rolling;        /* T_applied, saturated in every mode; the rest rolling's only */
    double F[3];            /* the floor's force (F_x, N, F_z) [N] */
    double centre[3];       /* the hull centre's velocity (X_dot, Y_dot, Z_dot) */
    double z[2];            /* the mode's event indicators (event_contact, event_slip) */
} SR_FloorEval;

/* dx at x in the contact's mode, and what the mode's indicators are there. */
SR_ModelStatus sr_floor_derivatives(const double p[SR_P_COUNT], const double in[SR_NU],
                                    const double x[SR_NX], const SR_Contact *contact,
                                    double dx[SR_NX], SR_FloorEval *ev);

/* dx alone, what the solver needs: in rolling without the floor's force (which dx does not
   need there: the slip and Y_dot stay 0, the friction does no work); else as above. */
SR_ModelStatus sr_floor_rates(const double p[SR_P_COUNT], const double in[SR_NU], const double x[SR_NX],
                              const SR_Contact *contact, double dx[SR_NX]);

/* The mode's event indicators at x where dx = sr_floor_rates there is known: rolling's from
   the accelerations in dx (no second evaluation of the dynamics), flight's from x. */
SR_ModelStatus sr_floor_indicators(const double p[SR_P_COUNT], const double in[SR_NU], const double x[SR_NX],
                                   const SR_Contact *contact, const double dx[SR_NX], double z[2]);

/* The floor's force F = (F_x, N, F_z) (0 in flight) and the mode's event indicators z
   differentiated: dF[i*SR_NX + k] = dF_i/dx_k, dFu[i*SR_NU + k] = dF_i/din_k, dz and dzu the
   same of z. Where |F_t| = 0 the kink of rolling's event_slip (mu N - |F_t|) is taken as
   mu dN, as friction_ratio's (sr_model.h). */
typedef struct {
    double F[3];
    double dF[3 * SR_NX], dFu[3 * SR_NU];
    double dz[2 * SR_NX], dzu[2 * SR_NU];
} SR_FloorJacobian;

/* J = d dx/dx of sr_floor_derivatives in the contact's mode, analytic: rolling's sr_jacobian
   with the floor's rows, else the free centre's accelerations differentiated through their
   solve; Ju = d dx/d in and fj where not NULL. */
SR_ModelStatus sr_floor_jacobian(const double p[SR_P_COUNT], const double in[SR_NU],
                                 const double x[SR_NX], const SR_Contact *contact,
                                 double J[SR_NX * SR_NX], double *Ju, SR_FloorJacobian *fj);

/* dE[k] = d energy / dx_k of sr_floor_energy: the free centre's K and V (the same as the
   rolling model's energy on the floor without slip, but not off it). */
void sr_floor_energy_gradient(const double p[SR_P_COUNT], const double x[SR_NX], double dE[SR_NX]);

/* K + V [J] at x, the potential's datum the hull centre on the floor (Y = R_s): the rolling
   model's energy output wherever the robot rolls. */
double sr_floor_energy(const double p[SR_P_COUNT], const double x[SR_NX]);

/* The switch where an indicator of the contact's mode is 0 or below at x: rolling to sliding
   (from zero slip, in the direction floor.py's slide_direction gives) or flight; sliding to
   rolling where the slip stops and the cone holds (else on along the slip), or flight; flight
   to the floor at touchdown, with the plastic landing's impulse. x's velocities change at a
   landing and a stop (*values_changed = 1); what they take of the energy goes to
   *impact_loss (landings) or to x's friction_work (the last of a slide's slip). Nothing
   happens where every indicator is positive. */
SR_ModelStatus sr_floor_switch(const double p[SR_P_COUNT], const double in[SR_NU],
                               double x[SR_NX], SR_Contact *contact, double *impact_loss,
                               int *values_changed);

/* The mode a start state is in: flight above the floor (Y > R_s, or on it and rising), a
   landing where it starts on the floor falling, else on the floor: sliding where it slips,
   else rolling where the cone holds. SR_BELOW_FLOOR where Y < R_s. */
SR_ModelStatus sr_floor_start(const double p[SR_P_COUNT], const double in[SR_NU],
                              double x[SR_NX], SR_Contact *contact, double *impact_loss);

#endif
