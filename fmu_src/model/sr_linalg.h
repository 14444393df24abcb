/* Small dense linear algebra for the model and its solver: no allocation. */
#ifndef SR_LINALG_H
#define SR_LINALG_H

/* Solve A x = b for a symmetric positive definite 4x4 A (row-major) by
   Cholesky. Returns 0, or -1 when A is not positive definite to working
   precision (for the model's mass matrix: a hull of negligible mass at
   theta = +-90 deg, see docs/model.md). */
int sr_spd4_solve(const double A[16], const double b[4], double x[4]);

/* Solve A X = B for SPD 4x4 A with several right-hand sides (B, X: 4 x nrhs,
   row-major, X may alias B). Returns 0 or -1 as sr_spd4_solve. */
int sr_spd4_solve_many(const double A[16], double *B, int nrhs);

/* LU factorisation with partial pivoting of an n x n row-major matrix, in
   place. Returns 0, or -1 when a pivot is zero. */
int sr_lu_factor(double *A, int n, int *pivot);
void sr_lu_solve(const double *LU, int n, const int *pivot, double *b);

#endif
