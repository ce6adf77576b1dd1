/* IDAS diagnostic driver for the el_tensegrity model (benchmarks only, not part of the library).
 *
 * Integrates x' = f(x, u(t), p) (the compiled CasADi function `ode_power` of the model, loaded with
 * dlopen from a content-hash cached library) with SUNDIALS IDAS (Debian's libsundials 6.4.1), written
 * as the residual F(t, y, y') = y' - f(y) = 0.  y = [x; e] where e are the power-balance integrals
 * (dissipated energies and motor works) when quad_mode = 0 (as el_tensegrity.sim.simulate does today);
 * with quad_mode = 1/2 they are IDAS quadratures (outside / inside the error test) and quad_mode = 3
 * drops them.
 *
 * The Newton matrix J = cj I - df/dy is assembled from column blocks of the compiled Jacobian (each
 * block a CasADi function with one sparse output, mapped to global rows/columns by the config), plus
 * the constant block d(q')/dv = I.  Linear solver: KLU (sparse, symbolic analysis reused) or the
 * SUNDIALS dense LU.
 *
 * What it measures, per internal step (IDA_ONE_STEP), when `record` is given: t, h, order, the
 * weighted local error components (ele_i * ewt_i, from IDAGetEstLocalErrors / IDAGetErrWeights: the
 * error test passes when their RMS is <= 1), cumulative counters, and the state.  At the end: counters
 * and the wall time split into residual evaluations, Jacobian evaluations (library call + scatter),
 * linear-solver setup (factorisation) and solve, and the rest (IDAS itself).
 *
 * Usage: idas_diag CONFIG   (a text file of "key values..." lines written by benchmarks/diagnose_step.py)
 * Output: one JSON object on stdout.
 */
#include <dlfcn.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include <idas/idas.h>
#include <nvector/nvector_serial.h>
#include <sunlinsol/sunlinsol_dense.h>
#include <sunlinsol/sunlinsol_klu.h>
#include <sunmatrix/sunmatrix_dense.h>
#include <sunmatrix/sunmatrix_sparse.h>

typedef long long int casadi_int;
typedef int (*cfun_t)(const double **, double **, casadi_int *, double *, int);
typedef int (*cwork_t)(casadi_int *, casadi_int *, casadi_int *, casadi_int *);
typedef const casadi_int *(*csp_t)(casadi_int);
typedef casadi_int (*cn_t)(void);
typedef int (*cint_t)(void);

#define MAXB 16

static double now(void) {
  struct timespec ts;
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return ts.tv_sec + 1e-9 * ts.tv_nsec;
}

/* ------------------------------------------------------------------ a compiled CasADi function */
typedef struct {
  cfun_t f;
  int mem;
  const double **arg;
  double **res;
  casadi_int *iw;
  double *w;
  casadi_int n_in, n_out;
  const casadi_int *sp_out0;
} Fn;

static void *xdlsym(void *lib, const char *name, int required) {
  void *s = dlsym(lib, name);
  if (!s && required) {
    fprintf(stderr, "symbol %s not found\n", name);
    exit(2);
  }
  return s;
}

static void load_fn(void *lib, const char *name, Fn *F) {
  char buf[512];
  F->f = (cfun_t)xdlsym(lib, name, 1);
  snprintf(buf, sizeof buf, "%s_work", name);
  cwork_t work = (cwork_t)xdlsym(lib, buf, 1);
  snprintf(buf, sizeof buf, "%s_n_in", name);
  F->n_in = ((cn_t)xdlsym(lib, buf, 1))();
  snprintf(buf, sizeof buf, "%s_n_out", name);
  F->n_out = ((cn_t)xdlsym(lib, buf, 1))();
  snprintf(buf, sizeof buf, "%s_sparsity_out", name);
  F->sp_out0 = ((csp_t)xdlsym(lib, buf, 1))(0);
  casadi_int sz_arg, sz_res, sz_iw, sz_w;
  work(&sz_arg, &sz_res, &sz_iw, &sz_w);
  F->arg = calloc(sz_arg + 1, sizeof(double *));
  F->res = calloc(sz_res + 1, sizeof(double *));
  F->iw = calloc(sz_iw + 1, sizeof(casadi_int));
  F->w = calloc(sz_w + 1, sizeof(double));
  snprintf(buf, sizeof buf, "%s_incref", name);
  void (*incref)(void) = (void (*)(void))xdlsym(lib, buf, 0);
  if (incref) incref();
  snprintf(buf, sizeof buf, "%s_checkout", name);
  cint_t co = (cint_t)xdlsym(lib, buf, 0);
  F->mem = co ? co() : 0;
}

/* CasADi compressed sparsity: [nrow, ncol, colind(ncol+1), row(nnz)], or [nrow, ncol, 1] if dense */
static void sp_info(const casadi_int *sp, casadi_int *nrow, casadi_int *ncol, const casadi_int **colind,
                    const casadi_int **row, casadi_int **dense_colind, casadi_int **dense_row) {
  *nrow = sp[0];
  *ncol = sp[1];
  if (sp[2] == 1) { /* dense */
    casadi_int *ci = malloc((*ncol + 1) * sizeof(casadi_int));
    casadi_int *ri = malloc((*nrow) * (*ncol) * sizeof(casadi_int) + 1);
    for (casadi_int c = 0; c <= *ncol; c++) ci[c] = c * (*nrow);
    for (casadi_int c = 0; c < *ncol; c++)
      for (casadi_int r = 0; r < *nrow; r++) ri[c * (*nrow) + r] = r;
    *colind = ci;
    *row = ri;
    *dense_colind = ci;
    *dense_row = ri;
  } else {
    *colind = sp + 2;
    *row = sp + 2 + *ncol + 1;
    *dense_colind = NULL;
    *dense_row = NULL;
  }
}

/* ------------------------------------------------------------------ problem data */
typedef struct {
  int nx, nq, nu, np, npow, ny, quad_mode;
  Fn rhs;
  int nblocks;
  int blk_slow[MAXB];   /* 1: refreshed only every slow_every Jacobian calls (or when q moved by slow_dq) */
  int slow_every, n_slow_evals;
  double slow_dq, *q_slow;
  long jac_calls;
  Fn blk[MAXB];
  int *blk_rows[MAXB], *blk_cols[MAXB]; /* local -> global */
  int blk_nr[MAXB], blk_nc[MAXB];
  casadi_int blk_nnz[MAXB];
  long *blk_map[MAXB]; /* nonzero of block -> index in the CSC data array of J (or dense index) */
  double *blk_val[MAXB];
  double *p;
  /* current chunk */
  double ca, cb, *ua, *ub, *u;
  double *xdot, *pow;
  /* CSC pattern of J */
  long nnzJ;
  sunindextype *colptr, *rowval;
  long *diag_pos;  /* position of (i, i) */
  long *ident_pos; /* position of (i, nq + i), i < nq: d(q')/dv = I */
  int dense;
  /* timers and counters */
  double t_rhs, t_jac, t_lsetup, t_lsolve;
  long n_rhs, n_jac, n_lsetup, n_lsolve;
} Prob;

static void torque_at(Prob *P, double t) {
  double s = (P->cb > P->ca) ? (t - P->ca) / (P->cb - P->ca) : 0.0;
  if (s < 0) s = 0;
  if (s > 1) s = 1;
  for (int k = 0; k < P->nu; k++) P->u[k] = P->ua[k] + (P->ub[k] - P->ua[k]) * s;
}

static int eval_rhs(Prob *P, double t, const double *x) {
  double t0 = now();
  torque_at(P, t);
  Fn *F = &P->rhs;
  F->arg[0] = x;
  F->arg[1] = P->u;
  F->arg[2] = P->p;
  F->res[0] = P->xdot;
  F->res[1] = P->pow;
  int flag = F->f(F->arg, F->res, F->iw, F->w, F->mem);
  P->t_rhs += now() - t0;
  P->n_rhs++;
  for (int i = 0; i < P->nx; i++)
    if (!isfinite(P->xdot[i])) return 1; /* recoverable: IDAS cuts the step */
  return flag;
}

static int resfn(realtype t, N_Vector yy, N_Vector yp, N_Vector rr, void *ud) {
  Prob *P = ud;
  double *y = N_VGetArrayPointer(yy), *ypd = N_VGetArrayPointer(yp), *r = N_VGetArrayPointer(rr);
  int flag = eval_rhs(P, t, y);
  if (flag) return flag;
  for (int i = 0; i < P->nx; i++) r[i] = ypd[i] - P->xdot[i];
  if (P->quad_mode == 0)
    for (int i = 0; i < P->npow; i++) r[P->nx + i] = ypd[P->nx + i] - P->pow[i];
  return 0;
}

static int rhsQ(realtype t, N_Vector yy, N_Vector yp, N_Vector rrQ, void *ud) {
  Prob *P = ud;
  int flag = eval_rhs(P, t, N_VGetArrayPointer(yy));
  if (flag) return flag;
  double *q = N_VGetArrayPointer(rrQ);
  for (int i = 0; i < P->npow; i++) q[i] = P->pow[i];
  return 0;
}

static int jacfn(realtype t, realtype cj, N_Vector yy, N_Vector yp, N_Vector rr, SUNMatrix JJ, void *ud,
                 N_Vector t1, N_Vector t2, N_Vector t3) {
  Prob *P = ud;
  double t0 = now();
  const double *y = N_VGetArrayPointer(yy);
  torque_at(P, t);
  double *data;
  if (P->dense) {
    SUNMatZero(JJ);
    data = SUNDenseMatrix_Data(JJ);
  } else {
    memcpy(SUNSparseMatrix_IndexPointers(JJ), P->colptr, (P->ny + 1) * sizeof(sunindextype));
    memcpy(SUNSparseMatrix_IndexValues(JJ), P->rowval, P->nnzJ * sizeof(sunindextype));
    data = SUNSparseMatrix_Data(JJ);
    memset(data, 0, P->nnzJ * sizeof(double));
  }
  for (int i = 0; i < P->ny; i++) data[P->diag_pos[i]] += cj;
  for (int i = 0; i < P->nq; i++) data[P->ident_pos[i]] -= 1.0;
  int refresh = 1;
  if (P->slow_every > 0) {
    refresh = (P->jac_calls % P->slow_every) == 0;
    if (!refresh && P->slow_dq > 0)
      for (int i = 0; i < P->nq; i++)
        if (fabs(y[i] - P->q_slow[i]) > P->slow_dq) {
          refresh = 1;
          break;
        }
    if (refresh) {
      memcpy(P->q_slow, y, P->nq * sizeof(double));
      P->n_slow_evals++;
    }
  }
  P->jac_calls++;
  for (int b = 0; b < P->nblocks; b++) {
    if (P->blk_map[b] == NULL) continue;
    Fn *F = &P->blk[b];
    if (P->blk_slow[b] && !refresh) { /* reuse the values of the last refresh */
      long *mp = P->blk_map[b];
      double *v = P->blk_val[b];
      for (casadi_int k = 0; k < P->blk_nnz[b]; k++)
        if (mp[k] >= 0) data[mp[k]] -= v[k];
      continue;
    }
    F->arg[0] = y;
    F->arg[1] = P->u;
    F->arg[2] = P->p;
    F->res[0] = P->blk_val[b];
    for (int k = 1; k < F->n_out; k++) F->res[k] = NULL;
    if (F->f(F->arg, F->res, F->iw, F->w, F->mem)) return 1;
    long *mp = P->blk_map[b];
    double *v = P->blk_val[b];
    for (casadi_int k = 0; k < P->blk_nnz[b]; k++)
      if (mp[k] >= 0) data[mp[k]] -= v[k];
  }
  P->t_jac += now() - t0;
  P->n_jac++;
  return 0;
}

/* timing wrappers around the linear solver's setup (factorisation) and solve */
static int (*orig_setup)(SUNLinearSolver, SUNMatrix);
static int (*orig_solve)(SUNLinearSolver, SUNMatrix, N_Vector, N_Vector, realtype);
static Prob *G;
static int wrap_setup(SUNLinearSolver S, SUNMatrix A) {
  double t0 = now();
  int f = orig_setup(S, A);
  G->t_lsetup += now() - t0;
  G->n_lsetup++;
  return f;
}
static int wrap_solve(SUNLinearSolver S, SUNMatrix A, N_Vector x, N_Vector b, realtype tol) {
  double t0 = now();
  int f = orig_solve(S, A, x, b, tol);
  G->t_lsolve += now() - t0;
  G->n_lsolve++;
  return f;
}

/* ------------------------------------------------------------------ Schur-complement dense solver
 * the library's (dense SUNMatrix filled by jacfn; size nq = 54 instead of a sparse LU of size 120) */
#include "../../el_tensegrity/sim/_sundials/schur.h"

/* ------------------------------------------------------------------ config parsing */
static void read_vec(FILE *fp, double *v, int n) {
  for (int i = 0; i < n; i++)
    if (fscanf(fp, "%lf", &v[i]) != 1) {
      fprintf(stderr, "config: vector too short\n");
      exit(2);
    }
}

static int cmp_idx(const void *a, const void *b) {
  long x = *(const long *)a, y = *(const long *)b;
  return (x > y) - (x < y);
}

static long *g_keys, g_nnz, g_ny;
static double mon_to, mon_td, mon_apex, mon_clear;
/* position of entry (r, c) in the sorted CSC keys (col * ny + row); -1 if absent */
static long find_pos(long r, long c) {
  long key = c * g_ny + r, lo = 0, hi = g_nnz - 1;
  while (lo <= hi) {
    long mid = (lo + hi) / 2;
    if (g_keys[mid] == key) return mid;
    if (g_keys[mid] < key) lo = mid + 1;
    else hi = mid - 1;
  }
  return -1;
}

int main(int argc, char **argv) {
  if (argc < 2) {
    fprintf(stderr, "usage: idas_diag CONFIG\n");
    return 2;
  }
  FILE *fp = fopen(argv[1], "r");
  if (!fp) {
    perror("config");
    return 2;
  }
  Prob P;
  memset(&P, 0, sizeof P);
  G = &P;
  char libpath[4096] = "", rhsname[256] = "ode_power", ls[32] = "klu", record[4096] = "";
  double *x0 = NULL, *atol = NULL, *qatol = NULL, rtol = 1e-6, qrtol = 1e-6, nlconv = 0, dcj = 0, maxstep = 0;
  double *massw = NULL, grav = 9.81, maxwall = 600;
  int maxord = 5, reps = 1, nchunks = 0, maxnef = 0, maxcor = 0;
  long maxsteps = 1000000;
  double *chunk_a = NULL, *chunk_b = NULL, *chunk_ua = NULL, *chunk_ub = NULL;
  char blkname[MAXB][256];
  /* the file is line oriented for keys; vectors follow their key on the same or next lines */
  char key[256];
  while (fscanf(fp, "%255s", key) == 1) {
    if (!strcmp(key, "nx")) fscanf(fp, "%d", &P.nx);
    else if (!strcmp(key, "nq")) fscanf(fp, "%d", &P.nq);
    else if (!strcmp(key, "nu")) fscanf(fp, "%d", &P.nu);
    else if (!strcmp(key, "np")) fscanf(fp, "%d", &P.np);
    else if (!strcmp(key, "npow")) fscanf(fp, "%d", &P.npow);
    else if (!strcmp(key, "lib")) fscanf(fp, "%4095s", libpath);
    else if (!strcmp(key, "rhs")) fscanf(fp, "%255s", rhsname);
    else if (!strcmp(key, "ls")) fscanf(fp, "%31s", ls);
    else if (!strcmp(key, "record")) fscanf(fp, "%4095s", record);
    else if (!strcmp(key, "rtol")) fscanf(fp, "%lf", &rtol);
    else if (!strcmp(key, "qrtol")) fscanf(fp, "%lf", &qrtol);
    else if (!strcmp(key, "nlconv")) fscanf(fp, "%lf", &nlconv);
    else if (!strcmp(key, "dcj")) fscanf(fp, "%lf", &dcj);
    else if (!strcmp(key, "maxstep")) fscanf(fp, "%lf", &maxstep);
    else if (!strcmp(key, "maxord")) fscanf(fp, "%d", &maxord);
    else if (!strcmp(key, "maxnef")) fscanf(fp, "%d", &maxnef);
    else if (!strcmp(key, "maxcor")) fscanf(fp, "%d", &maxcor);
    else if (!strcmp(key, "maxsteps")) fscanf(fp, "%ld", &maxsteps);
    else if (!strcmp(key, "reps")) fscanf(fp, "%d", &reps);
    else if (!strcmp(key, "maxwall")) fscanf(fp, "%lf", &maxwall);
    else if (!strcmp(key, "quad_mode")) fscanf(fp, "%d", &P.quad_mode);
    else if (!strcmp(key, "gravity")) fscanf(fp, "%lf", &grav);
    else if (!strcmp(key, "massw")) { /* node masses (row sums of the node mass matrix), nq / 3 values */
      massw = malloc((P.nq / 3) * sizeof(double));
      read_vec(fp, massw, P.nq / 3);
    }
    else if (!strcmp(key, "x0")) {
      x0 = malloc(P.nx * sizeof(double));
      read_vec(fp, x0, P.nx);
    } else if (!strcmp(key, "p")) {
      P.p = malloc(P.np * sizeof(double));
      read_vec(fp, P.p, P.np);
    } else if (!strcmp(key, "atol")) { /* nx + npow values */
      atol = malloc((P.nx + P.npow) * sizeof(double));
      read_vec(fp, atol, P.nx + P.npow);
    } else if (!strcmp(key, "qatol")) {
      qatol = malloc(P.npow * sizeof(double));
      read_vec(fp, qatol, P.npow);
    } else if (!strcmp(key, "chunks")) {
      fscanf(fp, "%d", &nchunks);
      chunk_a = malloc(nchunks * sizeof(double));
      chunk_b = malloc(nchunks * sizeof(double));
      chunk_ua = malloc(nchunks * P.nu * sizeof(double));
      chunk_ub = malloc(nchunks * P.nu * sizeof(double));
      for (int c = 0; c < nchunks; c++) {
        fscanf(fp, "%lf %lf", &chunk_a[c], &chunk_b[c]);
        read_vec(fp, chunk_ua + c * P.nu, P.nu);
        read_vec(fp, chunk_ub + c * P.nu, P.nu);
      }
    } else if (!strcmp(key, "slow_every")) fscanf(fp, "%d", &P.slow_every);
    else if (!strcmp(key, "slow_dq")) fscanf(fp, "%lf", &P.slow_dq);
    else if (!strcmp(key, "block") || !strcmp(key, "blockslow")) { /* block NAME nr rows... nc cols... */
      int b = P.nblocks++;
      P.blk_slow[b] = !strcmp(key, "blockslow");
      fscanf(fp, "%255s %d", blkname[b], &P.blk_nr[b]);
      P.blk_rows[b] = malloc(P.blk_nr[b] * sizeof(int));
      for (int i = 0; i < P.blk_nr[b]; i++) fscanf(fp, "%d", &P.blk_rows[b][i]);
      fscanf(fp, "%d", &P.blk_nc[b]);
      P.blk_cols[b] = malloc(P.blk_nc[b] * sizeof(int));
      for (int i = 0; i < P.blk_nc[b]; i++) fscanf(fp, "%d", &P.blk_cols[b][i]);
    } else {
      fprintf(stderr, "config: unknown key %s\n", key);
      return 2;
    }
  }
  fclose(fp);
  P.ny = P.nx + (P.quad_mode == 0 ? P.npow : 0);
  P.dense = !strcmp(ls, "dense") || !strcmp(ls, "schur");

  void *lib = dlopen(libpath, RTLD_NOW | RTLD_LOCAL);
  if (!lib) {
    fprintf(stderr, "dlopen: %s\n", dlerror());
    return 2;
  }
  load_fn(lib, rhsname, &P.rhs);
  P.q_slow = calloc(P.nq, sizeof(double));
  P.u = calloc(P.nu, sizeof(double));
  P.ua = calloc(P.nu, sizeof(double));
  P.ub = calloc(P.nu, sizeof(double));
  P.xdot = calloc(P.nx, sizeof(double));
  P.pow = calloc(P.npow + 1, sizeof(double));

  /* ---------------- pattern of J: diagonal, d(q')/dv, every block entry (rows >= ny dropped) */
  long cap = P.ny + P.nq;
  for (int b = 0; b < P.nblocks; b++) {
    load_fn(lib, blkname[b], &P.blk[b]);
    casadi_int nr, nc;
    const casadi_int *ci, *ri;
    casadi_int *dci, *dri;
    sp_info(P.blk[b].sp_out0, &nr, &nc, &ci, &ri, &dci, &dri);
    if (nr != P.blk_nr[b] || nc != P.blk_nc[b]) {
      fprintf(stderr, "block %s: output is %lldx%lld, config says %dx%d\n", blkname[b], nr, nc, P.blk_nr[b],
              P.blk_nc[b]);
      return 2;
    }
    P.blk_nnz[b] = ci[nc];
    cap += ci[nc];
  }
  long *keys = malloc(cap * sizeof(long)); /* key = col * ny + row */
  long nk = 0;
  for (int i = 0; i < P.ny; i++) keys[nk++] = (long)i * P.ny + i;
  for (int i = 0; i < P.nq; i++) keys[nk++] = (long)(P.nq + i) * P.ny + i;
  for (int b = 0; b < P.nblocks; b++) {
    casadi_int nr, nc;
    const casadi_int *ci, *ri;
    casadi_int *dci, *dri;
    sp_info(P.blk[b].sp_out0, &nr, &nc, &ci, &ri, &dci, &dri);
    for (casadi_int c = 0; c < nc; c++)
      for (casadi_int k = ci[c]; k < ci[c + 1]; k++) {
        int gr = P.blk_rows[b][ri[k]], gc = P.blk_cols[b][c];
        if (gr < P.ny && gc < P.ny) keys[nk++] = (long)gc * P.ny + gr;
      }
  }
  qsort(keys, nk, sizeof(long), cmp_idx);
  long nu_ = 0;
  for (long k = 0; k < nk; k++)
    if (nu_ == 0 || keys[k] != keys[nu_ - 1]) keys[nu_++] = keys[k];
  P.nnzJ = nu_;
  P.colptr = calloc(P.ny + 1, sizeof(sunindextype));
  P.rowval = malloc(P.nnzJ * sizeof(sunindextype));
  for (long k = 0; k < P.nnzJ; k++) {
    long c = keys[k] / P.ny, r = keys[k] % P.ny;
    P.rowval[k] = r;
    P.colptr[c + 1]++;
  }
  for (int c = 0; c < P.ny; c++) P.colptr[c + 1] += P.colptr[c];
  g_keys = keys;
  g_nnz = P.nnzJ;
  g_ny = P.ny;
#define POS(r, c) (P.dense ? (long)(c) * P.ny + (r) : find_pos((r), (c)))
  P.diag_pos = malloc(P.ny * sizeof(long));
  P.ident_pos = malloc(P.nq * sizeof(long));
  for (int i = 0; i < P.ny; i++) P.diag_pos[i] = POS(i, i);
  for (int i = 0; i < P.nq; i++) P.ident_pos[i] = POS(i, P.nq + i);
  long n_used_blocks = 0;
  for (int b = 0; b < P.nblocks; b++) {
    casadi_int nr, nc;
    const casadi_int *ci, *ri;
    casadi_int *dci, *dri;
    sp_info(P.blk[b].sp_out0, &nr, &nc, &ci, &ri, &dci, &dri);
    int any = 0;
    P.blk_map[b] = malloc((P.blk_nnz[b] + 1) * sizeof(long));
    P.blk_val[b] = malloc((P.blk_nnz[b] + 1) * sizeof(double));
    for (casadi_int c = 0; c < nc; c++)
      for (casadi_int k = ci[c]; k < ci[c + 1]; k++) {
        int gr = P.blk_rows[b][ri[k]], gc = P.blk_cols[b][c];
        P.blk_map[b][k] = (gr < P.ny && gc < P.ny) ? POS(gr, gc) : -1;
        if (P.blk_map[b][k] >= 0) any = 1;
      }
    if (!any) { /* e.g. the power rows when the powers are quadratures: never evaluated */
      free(P.blk_map[b]);
      P.blk_map[b] = NULL;
    } else
      n_used_blocks++;
  }

  /* ---------------- IDAS */
  SUNContext ctx;
  SUNContext_Create(NULL, &ctx);
  N_Vector yy = N_VNew_Serial(P.ny, ctx), yp = N_VNew_Serial(P.ny, ctx), av = N_VNew_Serial(P.ny, ctx);
  N_Vector ele = N_VNew_Serial(P.ny, ctx), ewt = N_VNew_Serial(P.ny, ctx);
  N_Vector yQ = N_VNew_Serial(P.npow > 0 ? P.npow : 1, ctx);
  double *A = N_VGetArrayPointer(av);
  for (int i = 0; i < P.ny; i++) A[i] = atol ? atol[i] : 1e-9;
  SUNMatrix J = P.dense ? SUNDenseMatrix(P.ny, P.ny, ctx) : SUNSparseMatrix(P.ny, P.ny, P.nnzJ, CSC_MAT, ctx);
  SUNLinearSolver LS = !strcmp(ls, "schur") ? schur_new(P.nq, P.nx, P.ny, ctx)
                       : P.dense                ? SUNLinSol_Dense(yy, J, ctx)
                                                : SUNLinSol_KLU(yy, J, ctx);
  orig_setup = LS->ops->setup;
  orig_solve = LS->ops->solve;
  LS->ops->setup = wrap_setup;
  LS->ops->solve = wrap_solve;

  FILE *rec = record[0] ? fopen(record, "wb") : NULL;
  int nrec = 10 + P.ny + P.nx;
  double *rbuf = malloc(nrec * sizeof(double));
  double *walls = malloc(reps * sizeof(double));
  long nsteps = 0, nre = 0, nsetups = 0, netf = 0, nni = 0, nncf = 0, nje = 0, nreQ = 0;
  int failed = 0;
  char failmsg[256] = "";
  double t_final = 0, *yfin = malloc(P.ny * sizeof(double)), *qfin = calloc(P.npow + 1, sizeof(double));
  double t_all = 0;
  for (int rep = 0; rep < reps; rep++) {
    FILE *recr = rep == 0 ? rec : NULL;
    P.t_rhs = P.t_jac = P.t_lsetup = P.t_lsolve = 0;
    P.n_rhs = P.n_jac = P.n_lsetup = P.n_lsolve = 0;
    P.n_slow_evals = 0;
    double *y = N_VGetArrayPointer(yy), *ypd = N_VGetArrayPointer(yp);
    for (int i = 0; i < P.nx; i++) y[i] = x0[i];
    for (int i = P.nx; i < P.ny; i++) y[i] = 0;
    N_VConst(0.0, yQ);
    void *mem = IDACreate(ctx);
    double tw0 = now();
    long steps_done = 0, tot_steps = 0, tot_re = 0, tot_set = 0, tot_etf = 0, tot_ni = 0, tot_ncf = 0,
         tot_je = 0, tot_reQ = 0;
    failed = 0;
    /* jump monitor: first take-off (lowest node above z = 0), the ballistic apex z + vz^2 / 2g of the
       COM at the first in-flight step (exact in flight: only gravity acts on the COM), clearance (max of
       the lowest node height in the first flight), first touch-down after it */
    int phase = 0; /* 0 before take-off, 1 in the first flight, 2 after the first touch-down */
    mon_to = mon_td = -1;
    mon_apex = mon_clear = NAN;
    for (int c = 0; c < nchunks && !failed; c++) {
      P.ca = chunk_a[c];
      P.cb = chunk_b[c];
      memcpy(P.ua, chunk_ua + c * P.nu, P.nu * sizeof(double));
      memcpy(P.ub, chunk_ub + c * P.nu, P.nu * sizeof(double));
      /* consistent y'(a) = f(y(a), u(a)) */
      eval_rhs(&P, P.ca, y);
      for (int i = 0; i < P.nx; i++) ypd[i] = P.xdot[i];
      if (P.quad_mode == 0)
        for (int i = 0; i < P.npow; i++) ypd[P.nx + i] = P.pow[i];
      if (c == 0) {
        IDAInit(mem, resfn, P.ca, yy, yp);
        IDASVtolerances(mem, rtol, av);
        IDASetUserData(mem, &P);
        IDASetLinearSolver(mem, LS, J);
        IDASetJacFn(mem, jacfn);
        IDASetMaxNumSteps(mem, maxsteps);
        if (maxord) IDASetMaxOrd(mem, maxord);
        if (nlconv > 0) IDASetNonlinConvCoef(mem, nlconv);
        if (dcj > 0) IDASetDeltaCjLSetup(mem, dcj);
        if (maxstep > 0) IDASetMaxStep(mem, maxstep);
        if (maxnef > 0) IDASetMaxErrTestFails(mem, maxnef);
        if (maxcor > 0) IDASetMaxNonlinIters(mem, maxcor);
        if (P.quad_mode == 1 || P.quad_mode == 2) {
          IDAQuadInit(mem, rhsQ, yQ);
          IDASetQuadErrCon(mem, P.quad_mode == 2);
          if (P.quad_mode == 2) {
            N_Vector qa = N_VNew_Serial(P.npow, ctx);
            for (int i = 0; i < P.npow; i++) N_VGetArrayPointer(qa)[i] = qatol ? qatol[i] : 1e-9;
            IDAQuadSVtolerances(mem, qrtol, qa);
          }
        }
      } else {
        IDAReInit(mem, P.ca, yy, yp);
        if (P.quad_mode == 1 || P.quad_mode == 2) IDAQuadReInit(mem, yQ);
      }
      IDASetStopTime(mem, P.cb);
      P.jac_calls = 0; /* the slow blocks are refreshed at the first Newton matrix of every chunk */
      double tret = P.ca;
      long ns0 = 0, nre0 = 0, nset0 = 0, netf0 = 0, nni0 = 0, nncf0 = 0, nje0 = 0, nreQ0 = 0;
      while (tret < P.cb) {
        int flag = IDASolve(mem, P.cb, &tret, yy, yp, IDA_ONE_STEP);
        if (flag < 0) {
          failed = 1;
          snprintf(failmsg, sizeof failmsg, "IDASolve flag %d at t = %.9g", flag, tret);
          break;
        }
        if (now() - tw0 > maxwall) {
          failed = 1;
          snprintf(failmsg, sizeof failmsg, "wall-time limit %.0f s reached at t = %.9g", maxwall, tret);
          break;
        }
        if (massw) {
          int nn = P.nq / 3;
          double zmin = 1e300, mz = 0, mvz = 0, mt = 0;
          for (int i = 0; i < nn; i++) {
            double z = y[3 * i + 2];
            if (z < zmin) zmin = z;
            mz += massw[i] * z;
            mvz += massw[i] * y[P.nq + 3 * i + 2];
            mt += massw[i];
          }
          if (phase == 0 && zmin > 0) {
            phase = 1;
            mon_to = tret;
            mon_apex = mz / mt + (mvz > 0 ? (mvz / mt) * (mvz / mt) / (2 * grav) : 0);
            mon_clear = zmin;
          } else if (phase == 1) {
            if (zmin <= 0) {
              phase = 2;
              mon_td = tret;
            } else if (zmin > mon_clear)
              mon_clear = zmin;
          }
        }
        if (recr) {
          double h;
          int k;
          IDAGetLastStep(mem, &h);
          IDAGetLastOrder(mem, &k);
          IDAGetEstLocalErrors(mem, ele);
          IDAGetErrWeights(mem, ewt);
          long a1, a2, a3, a4, a5, a6, a7;
          IDAGetNumSteps(mem, &a1);
          IDAGetNumResEvals(mem, &a2);
          IDAGetNumLinSolvSetups(mem, &a3);
          IDAGetNumErrTestFails(mem, &a4);
          IDAGetNumNonlinSolvIters(mem, &a5);
          IDAGetNumNonlinSolvConvFails(mem, &a6);
          IDAGetNumJacEvals(mem, &a7);
          double *e = N_VGetArrayPointer(ele), *w = N_VGetArrayPointer(ewt);
          rbuf[0] = tret;
          rbuf[1] = h;
          rbuf[2] = k;
          rbuf[3] = tot_steps + a1;
          rbuf[4] = tot_re + a2;
          rbuf[5] = tot_set + a3;
          rbuf[6] = tot_etf + a4;
          rbuf[7] = tot_ni + a5;
          rbuf[8] = tot_ncf + a6;
          rbuf[9] = tot_je + a7;
          for (int i = 0; i < P.ny; i++) rbuf[10 + i] = e[i] * w[i];
          for (int i = 0; i < P.nx; i++) rbuf[10 + P.ny + i] = y[i];
          fwrite(rbuf, sizeof(double), nrec, recr);
        }
      }
      IDAGetNumSteps(mem, &ns0);
      IDAGetNumResEvals(mem, &nre0);
      IDAGetNumLinSolvSetups(mem, &nset0);
      IDAGetNumErrTestFails(mem, &netf0);
      IDAGetNumNonlinSolvIters(mem, &nni0);
      IDAGetNumNonlinSolvConvFails(mem, &nncf0);
      IDAGetNumJacEvals(mem, &nje0);
      if (P.quad_mode == 1 || P.quad_mode == 2) {
        IDAGetQuadNumRhsEvals(mem, &nreQ0);
        double tq;
        IDAGetQuad(mem, &tq, yQ);
      }
      /* IDAReInit resets the counters: accumulate per chunk */
      tot_steps += ns0;
      tot_re += nre0;
      tot_set += nset0;
      tot_etf += netf0;
      tot_ni += nni0;
      tot_ncf += nncf0;
      tot_je += nje0;
      tot_reQ += nreQ0;
      steps_done += ns0;
      t_final = tret;
    }
    double wall = now() - tw0;
    walls[rep] = wall;
    t_all += wall;
    nsteps = tot_steps;
    nre = tot_re;
    nsetups = tot_set;
    netf = tot_etf;
    nni = tot_ni;
    nncf = tot_ncf;
    nje = tot_je;
    nreQ = tot_reQ;
    for (int i = 0; i < P.ny; i++) yfin[i] = y[i];
    if (P.quad_mode == 1 || P.quad_mode == 2)
      for (int i = 0; i < P.npow; i++) qfin[i] = N_VGetArrayPointer(yQ)[i];
    else if (P.quad_mode == 0)
      for (int i = 0; i < P.npow; i++) qfin[i] = y[P.nx + i];
    IDAFree(&mem);
    if (failed) break;
  }
  if (rec) fclose(rec);
  /* median wall */
  for (int i = 0; i < reps; i++)
    for (int j = i + 1; j < reps; j++)
      if (walls[j] < walls[i]) {
        double t = walls[i];
        walls[i] = walls[j];
        walls[j] = t;
      }
  double wmed = walls[reps / 2];
  printf("{\"ok\": %s, \"message\": \"%s\", \"t_final\": %.17g, \"ny\": %d, \"nnzJ\": %ld, \"nsteps\": %ld, "
         "\"nre\": %ld, \"nreQ\": %ld, \"nsetups\": %ld, \"njac\": %ld, \"netf\": %ld, \"nni\": %ld, \"nncf\": %ld, "
         "\"wall_s\": %.6g, \"wall_min_s\": %.6g, \"reps\": %d, \"t_rhs_s\": %.6g, \"n_rhs\": %ld, \"t_jac_s\": %.6g, "
         "\"n_jac\": %ld, \"t_lsetup_s\": %.6g, \"n_lsetup\": %ld, \"t_lsolve_s\": %.6g, \"n_lsolve\": %ld, "
         "\"blocks_used\": %ld, \"n_slow_evals\": %d, \"t_takeoff\": %.17g, \"t_touchdown\": %.17g, \"apex_com_z\": %.17g, "
         "\"clearance\": %.17g, \"x_final\": [",
         failed ? "false" : "true", failmsg, t_final, P.ny, P.nnzJ, nsteps, nre, nreQ, nsetups, nje, netf, nni,
         nncf, wmed, walls[0], reps, P.t_rhs, P.n_rhs, P.t_jac, P.n_jac, P.t_lsetup, P.n_lsetup, P.t_lsolve,
         P.n_lsolve, n_used_blocks, P.n_slow_evals, mon_to, mon_td, isnan(mon_apex) ? -1.0 : mon_apex,
         isnan(mon_clear) ? -1.0 : mon_clear);
  for (int i = 0; i < P.nx; i++) printf("%s%.17g", i ? ", " : "", yfin[i]);
  printf("], \"e_final\": [");
  for (int i = 0; i < P.npow; i++) printf("%s%.17g", i ? ", " : "", qfin[i]);
  printf("]}\n");
  return failed ? 1 : 0;
}
