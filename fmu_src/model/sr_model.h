/* The spherical robot's continuous dynamics: state derivatives, servo law,
   outputs and their analytic Jacobians. Pure functions of (parameters,
   inputs, state); no FMI here. One source for every model: the model's
   generated sr_variables.h and sr_equations.h say how many angles q it has
   (SR_NQ) and where psi and beta are among them. */
#ifndef SR_MODEL_H
#define SR_MODEL_H

#include <stddef.h>
#include "sr_variables.h"
#include "sr_equations.h"
#include "sr_status.h"

/* Everything the dynamics evaluate besides dx, kept so that outputs need no
   second evaluation. */
typedef struct {
    double M[SR_NQ * SR_NQ];   /* reduced mass matrix */
    double f[SR_NQ];           /* M u_dot = f + B (T_s, T_p): T_s on psi, T_p on beta */
    double u_dot[SR_NQ];
    double T_applied[2];   /* (T_s, T_p) after the servo law and the motors' limits */
    double saturated[2];   /* 1 where the motor gives less than the law asks */
    double v_rolling[2];   /* (X_dot, Z_dot) */
} SR_Eval;

/* The torques the motors give at x, T = (T_s, T_p): those the servo law asks (the inputs
   alone with servo = false), within the motors' limits (the generated sr_eq_motor_limits);
   saturated[j] = 1 where motor j gives less than asked. */
void sr_motor_torques(const double p[SR_P_COUNT], const double in[SR_NU], const double x[SR_NX],
                      double T[2], double saturated[2]);
/* dT[j*SR_NX + k] = d T_j / d x_k, dTu[j*SR_NU + k] = d T_j / d in_k of sr_motor_torques. */
void sr_motor_torque_jacobian(const double p[SR_P_COUNT], const double in[SR_NU], const double x[SR_NX],
                              double dT[2 * SR_NX], double dTu[2 * SR_NU]);

/* The motors' event indicators at x (the outputs event_T_s_upper, event_T_s_lower,
   event_T_p_upper, event_T_p_lower, the generated sr_eq_motor_indicators): the torque each
   motor can give less the torque asked, on either side, 1 without a limit; a saturated flag
   switches where one crosses 0. */
#define SR_MOTOR_INDICATORS 4
void sr_motor_indicators(const double p[SR_P_COUNT], const double in[SR_NU], const double x[SR_NX],
                         double z[SR_MOTOR_INDICATORS]);
/* the indicators are a run of outputs in the table, event_T_s_upper first */
typedef char sr_motor_indicators_are_a_run[(SR_Y_event_T_p_lower - SR_Y_event_T_s_upper == 3 &&
                                            SR_Y_event_T_s_lower == SR_Y_event_T_s_upper + 1 &&
                                            SR_Y_event_T_p_upper == SR_Y_event_T_s_upper + 2) ? 1 : -1];

/* The saturation flags as a model hands them over (T_s_saturated, T_p_saturated): discrete, so
   once a run has started they are those held, set where it starts, at each event (Model
   Exchange) and at the end of each step (Co-Simulation); before it, the state's. Plain doubles:
   part of the model's memory, which FMU states copy. */
typedef struct {
    double saturated[2];
    double held;                /* 1 once a run has started */
} SR_HeldFlags;
/* flags->saturated from the state x, held from now on */
void sr_hold_flags(const double p[SR_P_COUNT], const double in[SR_NU], const double x[SR_NX],
                   SR_HeldFlags *flags);
/* y's flags: the held ones, or before a run the state's (evaluated, sr_motor_torques') */
void sr_flag_outputs(const SR_HeldFlags *flags, const double evaluated[2], double y[SR_NY]);

/* 1 where x is within SR_COORDINATE_MARGIN of the coordinates' singularity (the free yoke's
   theta = +-90 deg), where the equations lose their meaning before M turns singular. */
int sr_at_coordinate_singularity(const double x[SR_NX]);

/* dx = dx/dt at x. Returns SR_SINGULAR when the mass matrix is not positive
   definite and SR_NONFINITE when any result is not a finite number; dx is then
   not meaningful. The mass matrix stays regular at theta = +-90 deg (the Euler
   angles' gimbal lock): only a hull of negligible mass (m_H below about
   1e-12 kg) makes it singular (docs/model.md). */
SR_ModelStatus sr_derivatives(const double p[SR_P_COUNT], const double in[SR_NU],
                              const double x[SR_NX], double dx[SR_NX], SR_Eval *ev);

/* J[i*SR_NX + k] = d dx_i / d x_k and Ju[i*SR_NU + k] = d dx_i / d in_k
   (Ju may be NULL), from the SymPy-generated partial derivatives. */
SR_ModelStatus sr_jacobian(const double p[SR_P_COUNT], const double in[SR_NU],
                           const double x[SR_NX], double J[SR_NX * SR_NX], double *Ju);

/* Outputs X_dot, Z_dot, energy, T_s_applied, T_p_applied, normal_force, friction_ratio,
   T_s_saturated, T_p_saturated (as the state gives them: the hooks hand over the flags they
   hold, which change at events only) and the motors' indicators. */
void sr_outputs(const double p[SR_P_COUNT], const double in[SR_NU], const double x[SR_NX], const SR_Eval *ev,
                double y[SR_NY]);

/* The floor's force on the robot F = (F_x, N, F_z) [N], world frame, Y up, at the state x
   with the accelerations u_dot (dx at x from SR_X_phi_dot on): the weight plus the rate of
   the bodies' linear momentum, which rolling on the floor needs (the generated
   sr_eq_contact). N is the output normal_force. */
void sr_contact_force(const double p[SR_P_COUNT], const double x[SR_NX],
                      const double u_dot[SR_NQ], double F[3]);

/* friction_ratio from the contact force: |(F_x, F_z)| / N, capped at SR_FRICTION_RATIO_MAX,
   which it is also where N <= 0 (no friction coefficient holds a contact that would have
   to pull): finite, and continuous but where both forces vanish. */
#define SR_FRICTION_RATIO_MAX 1e6
double sr_friction_ratio(const double F[3]);

/* dy/dx and dy/din for the outputs above: Yx[i*SR_NX + k], Yu[i*SR_NU + k]. u_dot, J and Ju
   at (p, in, x): the accelerations (dx from SR_X_phi_dot on) and their Jacobians as
   sr_derivatives and sr_jacobian give them (the contact force depends on u_dot). Where the
   tangential force is 0, friction_ratio's derivative is taken as 0 (|F_t| has a kink there;
   central differences give 0 too); where the ratio is capped, 0. */
void sr_output_jacobian(const double p[SR_P_COUNT], const double in[SR_NU],
                        const double x[SR_NX], const double u_dot[SR_NQ],
                        const double J[SR_NX * SR_NX], const double Ju[SR_NX * SR_NU],
                        double Yx[SR_NY * SR_NX], double Yu[SR_NY * SR_NU]);

/* The pieces of sr_output_jacobian that the Coulomb floor's outputs share: the contact force
   F = (F_x, N, F_z) of rolling and dF[i*SR_NX + k] = dF_i/dx_k, dFu[i*SR_NU + k] = dF_i/din_k
   (u_dot, J, Ju as there); friction_ratio's derivative out[k] from F and dF[i*n + k] (n
   columns), 0 where the ratio is capped or F_t = 0; the motors' indicators' dz[j*SR_NX + k],
   dzu[j*SR_NU + k], event_T_s_upper first. */
void sr_contact_force_jacobian(const double p[SR_P_COUNT], const double x[SR_NX],
                               const double u_dot[SR_NQ], const double J[SR_NX * SR_NX],
                               const double Ju[SR_NX * SR_NU], double F[3],
                               double dF[3 * SR_NX], double dFu[3 * SR_NU]);
void sr_friction_ratio_derivative(const double F[3], const double *dF, int n, double *out);
void sr_motor_indicator_jacobian(const double p[SR_P_COUNT], const double in[SR_NU], const double x[SR_NX],
                                 double dz[SR_MOTOR_INDICATORS * SR_NX], double dzu[SR_MOTOR_INDICATORS * SR_NU]);

/* Kinetic plus potential energy at x. */
double sr_energy(const double p[SR_P_COUNT], const double x[SR_NX]);

/* Whether the parameters describe a robot that can be built (R_p < R_s) and a motor set
   that means something (psi_dot_max needs T_s_max, beta_dot_ref_max needs d_beta):
   0, else -1 with the reason written to why. The range of each parameter on
   its own is the variable table's, checked by the instance. */
int sr_check_physical(const double p[SR_P_COUNT], char *why, size_t why_size);

/* What a failure of the functions above means at (p, x), in words, naming
   the configuration (x may be NULL when it is not known) and the parameters
   that cause it. */
void sr_explain_failure(SR_ModelStatus st, const double p[SR_P_COUNT], const double x[SR_NX],
                        char *text, size_t size);

#endif
