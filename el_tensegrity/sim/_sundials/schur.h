/* The Schur-complement linear solver of el_tensegrity's IDAS code (a SUNDIALS 6 custom SUNLinearSolver on
 * a dense SUNMatrix).  Shared by the library backend (idas_backend.c) and the diagnostic driver
 * (benchmarks/c/idas_diag.c), which include this file.
 *
 * The Newton matrix of y' = g(y) with y = [q; v; e] and q' = v has the block form
 *     [ cj I    -I        0   ]   rows q
 *     [ -A_q    cj I-A_v  0   ]   rows v  (A = dv'/dx)
 *     [ -P_q    -P_v      cj I]   rows e  (power integrals, if present)
 * Eliminating dv = cj dq - r_q gives the nq x nq system (J_vq + cj J_vv) dq = r_v + J_vv r_q, solved by a
 * dense LU with partial pivoting; the power rows follow by back substitution.  The caller guarantees the
 * q rows (cj on the diagonal, -1 at (i, nq + i), nothing else). */
#ifndef EL_TENSEGRITY_SCHUR_H
#define EL_TENSEGRITY_SCHUR_H

#include <math.h>
#include <stdlib.h>

#include <sundials/sundials_linearsolver.h>
#include <sunmatrix/sunmatrix_dense.h>

typedef struct {
  int nq, nx, ny;
  double *S, *rhs, cj;
  int *piv;
} Schur;

static SUNLinearSolver_Type schur_gettype(SUNLinearSolver LS) { return SUNLINEARSOLVER_DIRECT; }
static SUNLinearSolver_ID schur_getid(SUNLinearSolver LS) { return SUNLINEARSOLVER_CUSTOM; }
static int schur_initialize(SUNLinearSolver LS) { return 0; }
static sunindextype schur_lastflag(SUNLinearSolver LS) { return 0; }
static int schur_free(SUNLinearSolver LS) {
  if (!LS) return 0;
  Schur *c = LS->content;
  if (c) {
    free(c->S);
    free(c->rhs);
    free(c->piv);
    free(c);
  }
  LS->content = NULL;
  SUNLinSolFreeEmpty(LS);
  return 0;
}

#define JE(r, col) J[(long)(col) * ny + (r)]
static int schur_setup(SUNLinearSolver LS, SUNMatrix A) {
  Schur *c = LS->content;
  const double *J = SUNDenseMatrix_Data(A);
  int n = c->nq, ny = c->ny;
  c->cj = JE(0, 0);
  double *M = c->S;
  for (int i = 0; i < n; i++)
    for (int j = 0; j < n; j++) M[i * n + j] = JE(n + i, j) + c->cj * JE(n + i, n + j);
  for (int k = 0; k < n; k++) { /* LU with partial pivoting, row major, in place */
    int p = k;
    double amax = fabs(M[k * n + k]);
    for (int i = k + 1; i < n; i++)
      if (fabs(M[i * n + k]) > amax) {
        amax = fabs(M[i * n + k]);
        p = i;
      }
    c->piv[k] = p;
    if (amax == 0) return k + 1; /* singular: recoverable (IDAS retries with a smaller step) */
    if (p != k)
      for (int j = 0; j < n; j++) {
        double t = M[k * n + j];
        M[k * n + j] = M[p * n + j];
        M[p * n + j] = t;
      }
    double inv = 1.0 / M[k * n + k];
    for (int i = k + 1; i < n; i++) {
      double l = M[i * n + k] * inv;
      M[i * n + k] = l;
      if (l != 0)
        for (int j = k + 1; j < n; j++) M[i * n + j] -= l * M[k * n + j];
    }
  }
  return 0;
}

static int schur_solve(SUNLinearSolver LS, SUNMatrix A, N_Vector xv, N_Vector bv, realtype tol) {
  Schur *c = LS->content;
  const double *J = SUNDenseMatrix_Data(A);
  const double *b = N_VGetArrayPointer(bv);
  double *x = N_VGetArrayPointer(xv);
  int n = c->nq, nx = c->nx, ny = c->ny;
  double *r = c->rhs, *M = c->S;
  for (int i = 0; i < n; i++) r[i] = b[n + i];
  for (int j = 0; j < n; j++) {
    double bj = b[j];
    if (bj != 0)
      for (int i = 0; i < n; i++) r[i] += JE(n + i, n + j) * bj;
  }
  for (int k = 0; k < n; k++)
    if (c->piv[k] != k) {
      double t = r[k];
      r[k] = r[c->piv[k]];
      r[c->piv[k]] = t;
    }
  for (int i = 0; i < n; i++) {
    double s = r[i];
    for (int j = 0; j < i; j++) s -= M[i * n + j] * r[j];
    r[i] = s;
  }
  for (int i = n - 1; i >= 0; i--) {
    double s = r[i];
    for (int j = i + 1; j < n; j++) s -= M[i * n + j] * r[j];
    r[i] = s / M[i * n + i];
  }
  for (int i = 0; i < n; i++) {
    x[i] = r[i];
    x[n + i] = c->cj * r[i] - b[i];
  }
  for (int i = nx; i < ny; i++) x[i] = b[i]; /* power rows: cj de + J_ex dx = b_e (column by column) */
  for (int j = 0; j < nx; j++) {
    double xj = x[j];
    if (xj != 0)
      for (int i = nx; i < ny; i++) x[i] -= JE(i, j) * xj;
  }
  for (int i = nx; i < ny; i++) x[i] /= c->cj;
  return 0;
}
#undef JE

static SUNLinearSolver schur_new(int nq, int nx, int ny, SUNContext ctx) {
  SUNLinearSolver LS = SUNLinSolNewEmpty(ctx);
  if (!LS) return NULL;
  LS->ops->gettype = schur_gettype;
  LS->ops->getid = schur_getid;
  LS->ops->initialize = schur_initialize;
  LS->ops->setup = schur_setup;
  LS->ops->solve = schur_solve;
  LS->ops->lastflag = schur_lastflag;
  LS->ops->free = schur_free;
  Schur *c = calloc(1, sizeof(Schur));
  c->nq = nq;
  c->nx = nx;
  c->ny = ny;
  c->S = malloc((size_t)nq * nq * sizeof(double));
  c->rhs = malloc(nq * sizeof(double));
  c->piv = malloc(nq * sizeof(int));
  LS->content = c;
  return LS;
}

#endif
