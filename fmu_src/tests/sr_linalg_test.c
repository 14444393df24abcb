/* sr_linalg_test: the dense solvers against residuals, on matrices that
   force row interchanges (a solve that applied them in the wrong order once
   held the embedded solver at 0.5 ms steps without failing any other test).
   Exit status 0 when every residual is at round-off level. */
#include <math.h>
#include <stdio.h>
#include <string.h>
#include "sr_linalg.h"

#define N_MAX 33

static unsigned next_random(unsigned *state)
{
    *state = *state * 1103515245u + 12345u;
    return *state >> 8;
}

static double uniform(unsigned *state) { return (double)next_random(state) / (double)(1u << 24) - 0.5; }

/* max |A x - b| / (|A| |x| + |b|) for one random system of size n */
static double lu_residual(int n, unsigned seed, int *interchanges)
{
    double A[N_MAX * N_MAX], LU[N_MAX * N_MAX], b[N_MAX], x[N_MAX];
    int pivot[N_MAX];
    for (int i = 0; i < n * n; i++) A[i] = uniform(&seed);
    for (int i = 0; i < n; i++) b[i] = uniform(&seed);
    memcpy(LU, A, sizeof(double) * (size_t)(n * n));
    if (sr_lu_factor(LU, n, pivot) != 0) return INFINITY;
    for (int k = 0; k < n; k++) *interchanges += pivot[k] != k;
    memcpy(x, b, sizeof(double) * (size_t)n);
    sr_lu_solve(LU, n, pivot, x);
    double worst = 0.0;
    for (int i = 0; i < n; i++) {
        double r = -b[i], scale = fabs(b[i]);
        for (int j = 0; j < n; j++) {
            r += A[i * n + j] * x[j];
            scale += fabs(A[i * n + j] * x[j]);
        }
        worst = fmax(worst, fabs(r) / scale);
    }
    return worst;
}

static double spd_residual(int n, unsigned seed)
{
    double B[64] = {0}, A[64] = {0}, b[8] = {0}, x[8];
    for (int i = 0; i < n * n; i++) B[i] = uniform(&seed);
    for (int i = 0; i < n; i++) {
        for (int j = 0; j < n; j++) {
            double s = i == j ? 0.1 : 0.0;
            for (int k = 0; k < n; k++) s += B[i * n + k] * B[j * n + k];
            A[i * n + j] = s;
        }
        b[i] = uniform(&seed);
    }
    if (sr_spd_solve(n, A, b, x) != 0) return INFINITY;
    double worst = 0.0;
    for (int i = 0; i < n; i++) {
        double r = -b[i], scale = fabs(b[i]);
        for (int j = 0; j < n; j++) { r += A[i * n + j] * x[j]; scale += fabs(A[i * n + j] * x[j]); }
        worst = fmax(worst, fabs(r) / scale);
    }
    return worst;
}

int main(void)
{
    const int sizes[] = {2, 4, 11, 33};
    double worst = 0.0;
    int interchanges = 0;
    for (size_t s = 0; s < sizeof(sizes) / sizeof(sizes[0]); s++) {
        for (unsigned seed = 1; seed <= 200; seed++) worst = fmax(worst, lu_residual(sizes[s], seed, &interchanges));
    }
    double worst_spd = 0.0;
    /* the mass matrices' sizes: 4 (the paper's model), 5 (the free yoke), and the largest allowed */
    const int spd_sizes[] = {4, 5, 8};
    for (size_t s = 0; s < sizeof(spd_sizes) / sizeof(spd_sizes[0]); s++) {
        for (unsigned seed = 1; seed <= 1000; seed++) worst_spd = fmax(worst_spd, spd_residual(spd_sizes[s], seed));
    }
    const int ok = worst < 1e-12 && worst_spd < 1e-12 && interchanges > 0;
    printf("{\"lu_worst_relative_residual\": %.3g, \"row_interchanges\": %d, "
           "\"spd_worst_relative_residual\": %.3g, \"ok\": %s}\n",
           worst, interchanges, worst_spd, ok ? "true" : "false");
    return ok ? 0 : 1;
}
