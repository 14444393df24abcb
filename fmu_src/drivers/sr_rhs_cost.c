/* sr_rhs_cost: what one right-hand-side evaluation of the model costs,
   against evaluating the generated expressions alone (sr_eq_dynamics and
   sr_eq_rolling, no solve, no servo law), and what one Jacobian costs.
   Linked against the model sources, not the FMU, because the FMI API has
   no call that evaluates only the expressions.

     sr_rhs_cost [--calls N]      prints one JSON object (ns per call) */
#define _POSIX_C_SOURCE 200809L
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include "sr_model.h"
#include "sr_equations.h"

#define N_STATES 64

static double now_s(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

/* states spread over the manoeuvre's range, so that no branch predictor or
   cache sees one point only */
static void make_states(double x[N_STATES][SR_NX])
{
    unsigned seed = 12345u;
    for (int s = 0; s < N_STATES; s++) {
        for (int i = 0; i < SR_NX; i++) {
            seed = seed * 1103515245u + 12345u;
            const double r = (double)(seed >> 8) / (double)(1u << 24) - 0.5;   /* [-0.5, 0.5) */
            x[s][i] = i == SR_X_theta ? 0.5 * r : 4.0 * r;
        }
    }
}

int main(int argc, char **argv)
{
    long calls = 2000000;
    if (argc == 3 && strcmp(argv[1], "--calls") == 0) calls = atol(argv[2]);
    if (calls < N_STATES) { fprintf(stderr, "sr_rhs_cost: --calls must be >= %d\n", N_STATES); return 2; }
    double p[SR_P_COUNT], in[SR_NU] = {0.01, 0.02, 1.0, 0.26};
    for (size_t v = 0; v < SR_VARIABLE_COUNT; v++) {
        if (SR_VARIABLES[v].slot == SR_SLOT_PARAMETER) p[SR_VARIABLES[v].index] = SR_VARIABLES[v].start;
    }
    p[SR_P_servo] = 1.0;
    static double x[N_STATES][SR_NX];
    make_states(x);
    volatile double sink = 0.0;
    double M[SR_NQ * SR_NQ], f[SR_NQ], v[2], dx[SR_NX];
    static double J[SR_NX * SR_NX];
    SR_Eval ev;

    double t0 = now_s();
    for (long c = 0; c < calls; c++) {
        const double *xs = x[c % N_STATES];
        sr_eq_dynamics(p, &xs[SR_X_phi], &xs[SR_X_phi_dot], M, f);
        sr_eq_rolling(p, &xs[SR_X_phi], &xs[SR_X_phi_dot], v);
        sink += M[5] + f[2] + v[1];
    }
    const double ns_expressions = 1e9 * (now_s() - t0) / (double)calls;

    t0 = now_s();
    for (long c = 0; c < calls; c++) {
        if (sr_derivatives(p, in, x[c % N_STATES], dx, &ev) != SR_OK) { fprintf(stderr, "model failed\n"); return 1; }
        sink += dx[SR_X_psi_dot];
    }
    const double ns_rhs = 1e9 * (now_s() - t0) / (double)calls;

    const long jac_calls = calls / 4;
    t0 = now_s();
    for (long c = 0; c < jac_calls; c++) {
        if (sr_jacobian(p, in, x[c % N_STATES], J, NULL) != SR_OK) { fprintf(stderr, "model failed\n"); return 1; }
        sink += J[SR_NX * SR_X_psi_dot + SR_X_theta];
    }
    const double ns_jacobian = 1e9 * (now_s() - t0) / (double)jac_calls;

    printf("{\"calls\": %ld, \"ns_generated_expressions\": %.4g, \"ns_rhs\": %.4g, "
           "\"rhs_over_expressions\": %.4g, \"ns_jacobian\": %.4g, \"checksum\": %.6g}\n",
           calls, ns_expressions, ns_rhs, ns_rhs / ns_expressions, ns_jacobian, (double)sink);
    return 0;
}
