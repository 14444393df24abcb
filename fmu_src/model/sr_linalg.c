#include <math.h>
#include "sr_linalg.h"

/* Relative pivot threshold: below it the mass matrix is singular for all
   practical purposes and a solve would return garbage, not a result. */
#define SR_SPD_PIVOT_TOL 1e-12

/* The models' mass matrices are at most this big (the free-yoke model's is 5x5). */
#define SR_SPD_MAX 8

static inline int cholesky(int n, const double *A, double *L)
{
    double scale = 0.0;
    for (int i = 0; i < n; i++) scale = fmax(scale, fabs(A[i * n + i]));
    if (!(scale > 0.0) || !isfinite(scale)) return -1;
    for (int j = 0; j < n; j++) {
        double d = A[j * n + j];
        for (int k = 0; k < j; k++) d -= L[j * n + k] * L[j * n + k];
        if (!(d > SR_SPD_PIVOT_TOL * scale)) return -1;
        const double ljj = sqrt(d);
        L[j * n + j] = ljj;
        for (int i = j + 1; i < n; i++) {
            double s = A[i * n + j];
            for (int k = 0; k < j; k++) s -= L[i * n + k] * L[j * n + k];
            L[i * n + j] = s / ljj;
        }
    }
    return 0;
}

static inline void cholesky_solve(int n, const double *L, double *b, int stride)
{
    double y[SR_SPD_MAX];
    for (int i = 0; i < n; i++) {
        double s = b[i * stride];
        for (int k = 0; k < i; k++) s -= L[i * n + k] * y[k];
        y[i] = s / L[i * n + i];
    }
    for (int i = n - 1; i >= 0; i--) {
        double s = y[i];
        for (int k = i + 1; k < n; k++) s -= L[k * n + i] * b[k * stride];
        b[i * stride] = s / L[i * n + i];
    }
}

static inline int spd_solve(int n, const double *A, const double *b, double *x)
{
    double L[SR_SPD_MAX * SR_SPD_MAX];
    if (cholesky(n, A, L) != 0) return -1;
    for (int i = 0; i < n; i++) x[i] = b[i];
    cholesky_solve(n, L, x, 1);
    return 0;
}

static inline int spd_solve_many(int n, const double *A, double *B, int nrhs)
{
    double L[SR_SPD_MAX * SR_SPD_MAX];
    if (cholesky(n, A, L) != 0) return -1;
    for (int c = 0; c < nrhs; c++) cholesky_solve(n, L, B + c, nrhs);
    return 0;
}

/* The models' sizes get their own copies with n a constant, which the compiler unrolls:
   with n known only at run time the solves took a quarter of the right-hand side and
   Jacobian (callgrind). Same operations in the same order either way. */
int sr_spd_solve(int n, const double *A, const double *b, double *x)
{
    switch (n) {
    case 4: return spd_solve(4, A, b, x);
    case 5: return spd_solve(5, A, b, x);
    case 7: return spd_solve(7, A, b, x);      /* the free-centre models (the Coulomb floor) */
    case 8: return spd_solve(8, A, b, x);
    default: return n >= 1 && n <= SR_SPD_MAX ? spd_solve(n, A, b, x) : -1;
    }
}

int sr_spd_solve_many(int n, const double *A, double *B, int nrhs)
{
    switch (n) {
    case 4: return spd_solve_many(4, A, B, nrhs);
    case 5: return spd_solve_many(5, A, B, nrhs);
    case 7: return spd_solve_many(7, A, B, nrhs);
    case 8: return spd_solve_many(8, A, B, nrhs);
    default: return n >= 1 && n <= SR_SPD_MAX ? spd_solve_many(n, A, B, nrhs) : -1;
    }
}

int sr_lu_factor(double *A, int n, int *pivot)
{
    for (int k = 0; k < n; k++) {
        int p = k;
        double best = fabs(A[k * n + k]);
        for (int i = k + 1; i < n; i++) {
            const double v = fabs(A[i * n + k]);
            if (v > best) { best = v; p = i; }
        }
        pivot[k] = p;
        if (!(best > 0.0) || !isfinite(best)) return -1;
        if (p != k) {
            for (int j = 0; j < n; j++) {
                const double t = A[k * n + j];
                A[k * n + j] = A[p * n + j];
                A[p * n + j] = t;
            }
        }
        const double inv = 1.0 / A[k * n + k];
        for (int i = k + 1; i < n; i++) {
            const double m = A[i * n + k] * inv;
            A[i * n + k] = m;
            if (m != 0.0) {
                for (int j = k + 1; j < n; j++) A[i * n + j] -= m * A[k * n + j];
            }
        }
    }
    return 0;
}

void sr_lu_solve(const double *LU, int n, const int *pivot, double *b)
{
    /* the factorization swaps whole rows, multipliers included (as LAPACK's
       getrf): all interchanges first, then the substitutions */
    for (int k = 0; k < n; k++) {
        const int p = pivot[k];
        if (p != k) { const double t = b[k]; b[k] = b[p]; b[p] = t; }
    }
    for (int i = 1; i < n; i++) {
        double s = b[i];
        for (int k = 0; k < i; k++) s -= LU[i * n + k] * b[k];
        b[i] = s;
    }
    for (int i = n - 1; i >= 0; i--) {
        double s = b[i];
        for (int j = i + 1; j < n; j++) s -= LU[i * n + j] * b[j];
        b[i] = s / LU[i * n + i];
    }
}
