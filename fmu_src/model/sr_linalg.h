/* Small dense linear algebra for the model and its solver: no allocation. */
#ifndef SR_LINALG_H
#define SR_LINALG_H

/* Solve A x = b for a symmetric positive definite n x n A (row-major, n <= 8) by
   Cholesky. Returns 0, or -1 when A is not positive definite to working precision
   (for a model's mass matrix: docs/model.md says when that happens). */
int sr_spd_solve(int n, const double *A, const double *b, double *x);

/* Solve A X = B for SPD n x n A with several right-hand sides (B, X: n x nrhs,
   row-major, X may alias B). Returns 0 or -1 as sr_spd_solve. */
int sr_spd_solve_many(int n, const double *A, double *B, int nrhs);

/* LU factorisation with partial pivoting of an n x n row-major matrix, in
   place. Returns 0, or -1 when a pivot is zero. */
int sr_lu_factor(double *A, int n, int *pivot);
void sr_lu_solve(const double *LU, int n, const int *pivot, double *b);

#endif
