/* C unit test of the Coulomb floor's Jacobian off rolling (sr_floor_jacobian, sliding and
   flight): against central differences of sr_floor_rates at states drawn over the
   manoeuvres' range, with the servo ideal and then with motor limits and a slew limit (whose
   speed line and clamp enter the torques' derivatives). Run by tests/test_floor_fmu.py.

     sr_floor_jacobian_test_<model>   prints one JSON object; exit status 1 where an entry
                                      is off by more than TOLERANCE of its row's scale */
#define _POSIX_C_SOURCE 200809L
#include <math.h>
#include <stdio.h>
#include <string.h>
#include <time.h>
#include "sr_floor.h"

enum { N_STATES = 200 };
/* central differences at h = 1e-6 (1 + |x_k|) are good to about 5e-8 of a row's scale here (their
   error falls as h^2: 1e-4 gives 1e-4, 1e-5 1e-6 at the free yoke's worst entry, near zero slip);
   a wrong term is off by its own size */
#define TOLERANCE 1e-6
#ifndef CENTRAL_STEP
#define CENTRAL_STEP 1e-6
#endif

static double now_s(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

static double uniform(unsigned *seed, double low, double high)
{
    *seed = *seed * 1103515245u + 12345u;
    return low + (high - low) * (double)(*seed >> 8) / (double)(1u << 24);
}

static void draw_state(unsigned *seed, const double p[SR_P_COUNT], double x[SR_NX], SR_Contact *contact)
{
    for (int i = 0; i < SR_NX; i++) x[i] = 0.0;
    for (int k = 0; k < SR_NQ; k++) {
        x[SR_X_phi + k] = uniform(seed, -1.5, 1.5);
        x[SR_X_phi_dot + k] = uniform(seed, -3.0, 3.0);
    }
    x[SR_X_theta] = uniform(seed, -0.6, 0.6);
    x[SR_X_X] = uniform(seed, -1.0, 1.0);
    x[SR_X_Z] = uniform(seed, -1.0, 1.0);
    x[SR_X_slip_x] = uniform(seed, -0.3, 0.3);
    x[SR_X_slip_z] = uniform(seed, -0.3, 0.3);
    const double a = uniform(seed, 0.0, 6.283185307179586);
    contact->anchor[0] = cos(a);
    contact->anchor[1] = sin(a);
    if (uniform(seed, 0.0, 1.0) < 0.5) {
        contact->mode = SR_SLIDING;
        x[SR_X_Y] = p[SR_P_R_s];
    } else {
        contact->mode = SR_FLIGHT;
        x[SR_X_Y] = p[SR_P_R_s] + uniform(seed, 0.0, 0.05);
        x[SR_X_Y_dot] = uniform(seed, -1.0, 1.0);
    }
}

/* J by central differences of sr_floor_rates, and with forward ones (what the solver used
   before the analytic Jacobian: its cost is printed beside it) */
static int differences(const double p[SR_P_COUNT], const double in[SR_NU], const double x[SR_NX],
                       const SR_Contact *contact, double J[SR_NX * SR_NX], int central)
{
    double xp[SR_NX], f0[SR_NX], f1[SR_NX], f2[SR_NX];
    memcpy(xp, x, sizeof(xp));
    if (!central && sr_floor_rates(p, in, x, contact, f0) != SR_OK) return -1;
    for (int k = 0; k < SR_NX; k++) {
        const double h = (central ? CENTRAL_STEP : 1e-8) * (1.0 + fabs(x[k]));
        xp[k] = x[k] + h;
        if (sr_floor_rates(p, in, xp, contact, f1) != SR_OK) return -1;
        xp[k] = x[k] - h;
        if (central && sr_floor_rates(p, in, xp, contact, f2) != SR_OK) return -1;
        xp[k] = x[k];
        for (int i = 0; i < SR_NX; i++) {
            J[i * SR_NX + k] = central ? (f1[i] - f2[i]) / (2.0 * h) : (f1[i] - f0[i]) / h;
        }
    }
    return 0;
}

int main(void)
{
    double p[SR_P_COUNT], in[SR_NU] = {0.05, -0.03, 1.2, 0.26};
    for (size_t v = 0; v < SR_VARIABLE_COUNT; v++) {
        if (SR_VARIABLES[v].slot == SR_SLOT_PARAMETER) p[SR_VARIABLES[v].index] = SR_VARIABLES[v].start;
    }
    p[SR_P_servo] = 1.0;
    p[SR_P_mu] = 0.6;
    static double x[N_STATES][SR_NX];
    static SR_Contact contact[N_STATES];
    static double J[SR_NX * SR_NX], D[SR_NX * SR_NX];
    unsigned seed = 12345u;
    double worst = 0.0;
    int worst_row = -1, worst_col = -1, checked = 0;
    for (int limits = 0; limits < 2; limits++) {
        if (limits) {
            /* motors that saturate at these states: the clamp and the speed line act */
            p[SR_P_T_s_max] = 0.4;
            p[SR_P_T_p_max] = 0.3;
            p[SR_P_psi_dot_max] = 20.0;
            p[SR_P_beta_dot_ref_max] = 2.0;
        }
        for (int s = 0; s < N_STATES; s++) {
            draw_state(&seed, p, x[s], &contact[s]);
            if (sr_floor_jacobian(p, in, x[s], &contact[s], J, NULL, NULL) != SR_OK ||
                differences(p, in, x[s], &contact[s], D, 1) != 0) {
                fprintf(stderr, "sr_floor_jacobian_test: the model failed at state %d\n", s);
                return 1;
            }
            for (int i = 0; i < SR_NX; i++) {
                double scale = 1.0;
                for (int k = 0; k < SR_NX; k++) scale = fmax(scale, fabs(D[i * SR_NX + k]));
                for (int k = 0; k < SR_NX; k++) {
                    const double e = fabs(J[i * SR_NX + k] - D[i * SR_NX + k]) / scale;
                    if (e > worst) {
                        worst = e;
                        worst_row = i;
                        worst_col = k;
                    }
                }
            }
            checked++;
        }
    }
    /* the cost of one Jacobian, analytic and by forward differences, at the last states */
    volatile double sink = 0.0;
    const int rounds = 20;
    double t0 = now_s();
    for (int r = 0; r < rounds; r++) {
        for (int s = 0; s < N_STATES; s++) {
            if (sr_floor_jacobian(p, in, x[s], &contact[s], J, NULL, NULL) != SR_OK) return 1;
            sink += J[SR_X_phi_dot * SR_NX + SR_X_theta];
        }
    }
    const double ns_analytic = 1e9 * (now_s() - t0) / (rounds * N_STATES);
    t0 = now_s();
    for (int r = 0; r < rounds; r++) {
        for (int s = 0; s < N_STATES; s++) {
            if (differences(p, in, x[s], &contact[s], D, 0) != 0) return 1;
            sink += D[SR_X_phi_dot * SR_NX + SR_X_theta];
        }
    }
    const double ns_forward = 1e9 * (now_s() - t0) / (rounds * N_STATES);
    printf("{\"states\": %d, \"worst\": %.3g, \"worst_row\": %d, \"worst_column\": %d, \"tolerance\": %g, "
           "\"ns_analytic\": %.4g, \"ns_forward_differences\": %.4g, \"sink\": %g}\n",
           checked, worst, worst_row, worst_col, TOLERANCE, ns_analytic, ns_forward, (double)sink);
    return worst <= TOLERANCE ? 0 : 1;
}
