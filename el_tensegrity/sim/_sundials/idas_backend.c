/* el_tensegrity: the C SUNDIALS IDAS backend of the integrator layer (one knot interval per call).
 *
 * Compiled on demand by el_tensegrity/sim/sundials_backend.py (system compiler, libsundials-dev), cached
 * by the content hash of this source, the flags and the SUNDIALS version, loaded with ctypes.
 *
 * Problem (physical time t in [0, T], T the interval's duration in s):
 *     x' = f(x, u(t), p),   u(t) = u_a + (u_b - u_a) t / T,
 *     e' = P(x, u(t), p)    (power of every dissipation mechanism and motor, J/s),
 * f, P = the compiled CasADi Function `ode_power` of the model (loaded with dlopen from the content-hash
 * cached model library), written as the IDAS residual F(t, y, y') = y' - g(y) = 0 with y = [x; e] when the
 * power integrals are states inside the error test (power_states = 1), else y = x and e IDAS quadratures
 * outside the error test.
 *
 * Newton matrix J = cj I - dg/dy from the compiled Jacobian `jac_ode_power` with only its x groups
 * requested (NULL for the u and p outputs: the structured wrapper then skips them), evaluated and
 * factorised at IDAS's setups (its default policy: when cj changed by > 25 % or the Newton iteration
 * converged slowly or failed; reused in between).  Linear solvers:
 *   0 dense  — SUNDIALS dense LU of the ny x ny matrix;
 *   1 schur  — the Schur complement on the structure q' = v: the rows of q are [cj I, -I, 0], so
 *              dv = cj dq - r_q and (J_vq + cj J_vv) dq = r_v + J_vv r_q, a dense LU of size nq; the power
 *              rows (diagonal cj) by back substitution.
 * Errors: a non-finite right-hand side is a recoverable residual error (IDAS cuts the step); a failed
 * IDASolve returns its flag, the time and IDAS's message (captured, never printed); non-finite outputs
 * are an error, never returned as results.
 */
#include <dlfcn.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include <idas/idas.h>
#include <nvector/nvector_serial.h>
#include <sundials/sundials_config.h>
#include <sunlinsol/sunlinsol_dense.h>
#include <sunmatrix/sunmatrix_dense.h>

typedef long long int casadi_int;
typedef int (*cfun_t)(const double **, double **, casadi_int *, double *, int);
typedef int (*cwork_t)(casadi_int *, casadi_int *, casadi_int *, casadi_int *);
typedef const casadi_int *(*csp_t)(casadi_int);
typedef casadi_int (*cn_t)(void);
typedef int (*cint_t)(void);
typedef void (*cvoid_t)(void);
typedef void (*crel_t)(int);

#define MSG 1024

/* ------------------------------------------------------------------ a compiled CasADi function */
typedef struct {
  cfun_t f;
  int mem;
  const double **arg;
  double **res;
  casadi_int *iw;
  double *w;
  casadi_int n_in, n_out;
  csp_t sp_out;
  crel_t release;
  cvoid_t decref;
} Fn;

static int load_fn(void *lib, const char *name, Fn *F, char *err) {
  char buf[512];
  memset(F, 0, sizeof *F);
  F->f = (cfun_t)dlsym(lib, name);
  snprintf(buf, sizeof buf, "%s_work", name);
  cwork_t work = (cwork_t)dlsym(lib, buf);
  snprintf(buf, sizeof buf, "%s_n_in", name);
  cn_t n_in = (cn_t)dlsym(lib, buf);
  snprintf(buf, sizeof buf, "%s_n_out", name);
  cn_t n_out = (cn_t)dlsym(lib, buf);
  snprintf(buf, sizeof buf, "%s_sparsity_out", name);
  F->sp_out = (csp_t)dlsym(lib, buf);
  if (!F->f || !work || !n_in || !n_out || !F->sp_out) {
    snprintf(err, MSG, "the model library does not export %s (with _work, _n_in, _n_out, _sparsity_out)", name);
    return -1;
  }
  F->n_in = n_in();
  F->n_out = n_out();
  casadi_int sz_arg, sz_res, sz_iw, sz_w;
  work(&sz_arg, &sz_res, &sz_iw, &sz_w);
  F->arg = calloc(sz_arg + F->n_in + 1, sizeof(double *));
  F->res = calloc(sz_res + F->n_out + 1, sizeof(double *));
  F->iw = calloc(sz_iw + 1, sizeof(casadi_int));
  F->w = calloc(sz_w + 1, sizeof(double));
  snprintf(buf, sizeof buf, "%s_incref", name);
  cvoid_t incref = (cvoid_t)dlsym(lib, buf);
  if (incref) incref();
  snprintf(buf, sizeof buf, "%s_decref", name);
  F->decref = (cvoid_t)dlsym(lib, buf);
  snprintf(buf, sizeof buf, "%s_checkout", name);
  cint_t co = (cint_t)dlsym(lib, buf);
  F->mem = co ? co() : 0;
  snprintf(buf, sizeof buf, "%s_release", name);
  F->release = (crel_t)dlsym(lib, buf);
  return 0;
}

static void free_fn(Fn *F) {
  if (!F->f) return;
  if (F->release) F->release(F->mem);
  if (F->decref) F->decref();
  free(F->arg);
  free(F->res);
  free(F->iw);
  free(F->w);
  F->f = NULL;
}

/* CasADi compressed column sparsity [nrow, ncol, colind(ncol+1), row(nnz)] or [nrow, ncol, 1] (dense) */
typedef struct {
  casadi_int nrow, ncol, nnz;
  casadi_int *colind, *row;
} Sp;

static void sp_read(const casadi_int *sp, Sp *S) {
  S->nrow = sp[0];
  S->ncol = sp[1];
  S->colind = malloc((S->ncol + 1) * sizeof(casadi_int));
  if (sp[2] == 1) { /* CasADi marks a dense pattern by colind[0] = 1 (a valid colind starts at 0) */
    S->nnz = S->nrow * S->ncol;
    S->row = malloc((S->nnz + 1) * sizeof(casadi_int));
    for (casadi_int c = 0; c <= S->ncol; c++) S->colind[c] = c * S->nrow;
    for (casadi_int c = 0; c < S->ncol; c++)
      for (casadi_int r = 0; r < S->nrow; r++) S->row[c * S->nrow + r] = r;
  } else {
    const casadi_int *ci = sp + 2, *ri = sp + 2 + S->ncol + 1;
    S->nnz = ci[S->ncol];
    S->row = malloc((S->nnz + 1) * sizeof(casadi_int));
    memcpy(S->colind, ci, (S->ncol + 1) * sizeof(casadi_int));
    memcpy(S->row, ri, S->nnz * sizeof(casadi_int));
  }
}

/* ------------------------------------------------------------------ the solver object */
typedef struct {
  int nx, nq, nu, np, npow, ny, power_states, linsol, maxord;
  double rtol, max_step, T, dcj, deadline;
  int deadline_hit;
  long max_steps;
  void *lib;
  Fn rhs, jac;
  int jx_out, jp_out;
  Sp jx, jp;
  double *jx_val, *jp_val;
  double *p, *ua, *ub, *u, *xdot, *pow;
  SUNContext ctx;
  void *mem;
  N_Vector yy, yp, av, yQ;
  SUNMatrix J;
  SUNLinearSolver LS;
  int initialised;
  long n_rhs, n_jac;
  int jac_error;
  /* the event guard of IDAS's rootfinding (eb_run_roots): g = min_i y[z_idx[i]], the lowest node height (m) */
  int nz;
  int *z_idx;
  char msg[MSG], idas_msg[MSG];
} Solver;

static void torque_at(Solver *S, double t) {
  double s = S->T > 0 ? t / S->T : 0.0;
  if (s < 0) s = 0;
  if (s > 1) s = 1;
  for (int k = 0; k < S->nu; k++) S->u[k] = S->ua[k] + (S->ub[k] - S->ua[k]) * s;
}

static int eval_rhs(Solver *S, double t, const double *x) {
  torque_at(S, t);
  Fn *F = &S->rhs;
  F->arg[0] = x;
  F->arg[1] = S->u;
  F->arg[2] = S->p;
  F->res[0] = S->xdot;
  F->res[1] = S->pow;
  S->n_rhs++;
  if (F->f(F->arg, F->res, F->iw, F->w, F->mem)) return 1;
  for (int i = 0; i < S->nx; i++)
    if (!isfinite(S->xdot[i])) return 1; /* recoverable: IDAS cuts the step */
  for (int i = 0; i < S->npow; i++)
    if (!isfinite(S->pow[i])) return 1;
  return 0;
}

static double monotonic(void) {
  struct timespec ts;
  clock_gettime(CLOCK_MONOTONIC, &ts); /* the clock of Python's time.monotonic() on Linux */
  return ts.tv_sec + 1e-9 * ts.tv_nsec;
}

static int resfn(realtype t, N_Vector yy, N_Vector yp, N_Vector rr, void *ud) {
  Solver *S = ud;
  if (S->deadline > 0 && monotonic() > S->deadline) { /* the run's wall-clock limit: unrecoverable */
    S->deadline_hit = 1;
    return -1;
  }
  const double *y = N_VGetArrayPointer(yy), *ypd = N_VGetArrayPointer(yp);
  double *r = N_VGetArrayPointer(rr);
  int flag = eval_rhs(S, t, y);
  if (flag) return flag;
  for (int i = 0; i < S->nx; i++) r[i] = ypd[i] - S->xdot[i];
  if (S->power_states)
    for (int i = 0; i < S->npow; i++) r[S->nx + i] = ypd[S->nx + i] - S->pow[i];
  return 0;
}

static int rhsQ(realtype t, N_Vector yy, N_Vector yp, N_Vector rrQ, void *ud) {
  Solver *S = ud;
  int flag = eval_rhs(S, t, N_VGetArrayPointer(yy));
  if (flag) return flag;
  memcpy(N_VGetArrayPointer(rrQ), S->pow, S->npow * sizeof(double));
  return 0;
}

static int jacfn(realtype t, realtype cj, N_Vector yy, N_Vector yp, N_Vector rr, SUNMatrix JJ, void *ud,
                 N_Vector t1, N_Vector t2, N_Vector t3) {
  Solver *S = ud;
  const double *y = N_VGetArrayPointer(yy);
  torque_at(S, t);
  Fn *F = &S->jac;
  for (int k = 0; k < F->n_in; k++) F->arg[k] = NULL; /* out_xdot, out_power: not used */
  F->arg[0] = y;
  F->arg[1] = S->u;
  F->arg[2] = S->p;
  for (int k = 0; k < F->n_out; k++) F->res[k] = NULL; /* only the x groups are requested */
  F->res[S->jx_out] = S->jx_val;
  if (S->power_states) F->res[S->jp_out] = S->jp_val;
  S->n_jac++;
  if (F->f(F->arg, F->res, F->iw, F->w, F->mem)) return 1;
  long ny = S->ny;
  double *data = SUNDenseMatrix_Data(JJ);
  memset(data, 0, (size_t)ny * ny * sizeof(double));
  for (long i = 0; i < ny; i++) data[i * ny + i] = cj;
  for (casadi_int c = 0; c < S->jx.ncol; c++)
    for (casadi_int k = S->jx.colind[c]; k < S->jx.colind[c + 1]; k++) {
      double v = S->jx_val[k];
      if (!isfinite(v)) return 1;
      data[c * ny + S->jx.row[k]] -= v;
    }
  if (S->power_states)
    for (casadi_int c = 0; c < S->jp.ncol; c++)
      for (casadi_int k = S->jp.colind[c]; k < S->jp.colind[c + 1]; k++) {
        double v = S->jp_val[k];
        if (!isfinite(v)) return 1;
        data[c * ny + S->nx + S->jp.row[k]] -= v;
      }
  if (S->linsol == 1) /* the Schur solver needs the q rows to be exactly [cj I, -I, 0] */
    for (int i = 0; i < S->nq; i++)
      if (data[(long)(S->nq + i) * ny + i] != -1.0) {
        S->jac_error = 1;
        return -1;
      }
  return 0;
}

/* the contact guard (see Solver): IDAS locates its zero crossings on its interpolating polynomial */
static int rootfn(realtype t, N_Vector yy, N_Vector yp, realtype *g, void *ud) {
  Solver *S = ud;
  const double *y = N_VGetArrayPointer(yy);
  double zmin = y[S->z_idx[0]];
  for (int i = 1; i < S->nz; i++)
    if (y[S->z_idx[i]] < zmin) zmin = y[S->z_idx[i]];
  g[0] = zmin;
  return 0;
}

/* ------------------------------------------------------------------ Schur-complement dense solver */
#include "schur.h"

/* ------------------------------------------------------------------ IDAS messages */
static void errhandler(int code, const char *module, const char *function, char *msg, void *ud) {
  Solver *S = ud;
  snprintf(S->idas_msg, MSG, "%s", msg); /* kept for the error message; nothing is printed */
}

/* ------------------------------------------------------------------ the C API (ctypes) */
const char *eb_sundials_version(void) { return SUNDIALS_VERSION; }

const char *eb_message(void *h) { return ((Solver *)h)->msg; }

void eb_free(void *h);

/* A solver for one model library.  atol: ny values (states, then the power integrals when power_states)
 * or, without power_states, nx values.  linsol 0 dense, 1 schur.  Returns NULL with err filled on failure. */
void *eb_new(const char *libpath, const char *rhs_name, const char *jac_name, int jx_out, int jp_out, int nx, int nq,
             int nu, int np, int npow, int power_states, int linsol, double rtol, const double *atol, long max_steps,
             int maxord, double dcj, char *err) {
  Solver *S = calloc(1, sizeof(Solver));
  S->nx = nx;
  S->nq = nq;
  S->nu = nu;
  S->np = np;
  S->npow = npow;
  S->power_states = power_states;
  S->ny = nx + (power_states ? npow : 0);
  S->linsol = linsol;
  S->rtol = rtol;
  S->max_steps = max_steps;
  S->maxord = maxord;
  S->dcj = dcj;
  S->jx_out = jx_out;
  S->jp_out = jp_out;
  S->lib = dlopen(libpath, RTLD_NOW | RTLD_LOCAL);
  if (!S->lib) {
    snprintf(err, MSG, "dlopen of the model library failed: %s", dlerror());
    free(S);
    return NULL;
  }
  if (load_fn(S->lib, rhs_name, &S->rhs, err) || load_fn(S->lib, jac_name, &S->jac, err)) {
    eb_free(S);
    return NULL;
  }
  if (jx_out < 0 || jx_out >= S->jac.n_out || jp_out < 0 || jp_out >= S->jac.n_out || S->jac.n_in < 3 ||
      S->rhs.n_in != 3 || S->rhs.n_out != 2) {
    snprintf(err, MSG, "unexpected signature of %s / %s", rhs_name, jac_name);
    eb_free(S);
    return NULL;
  }
  sp_read(S->jac.sp_out(jx_out), &S->jx);
  sp_read(S->jac.sp_out(jp_out), &S->jp);
  if (S->jx.nrow != nx || S->jx.ncol != nx || S->jp.nrow != npow || S->jp.ncol != nx) {
    snprintf(err, MSG, "Jacobian blocks are %lldx%lld and %lldx%lld, expected %dx%d and %dx%d", S->jx.nrow,
             S->jx.ncol, S->jp.nrow, S->jp.ncol, nx, nx, npow, nx);
    eb_free(S);
    return NULL;
  }
  if (linsol == 1) /* the structure q' = v: the q rows of dxdot/dx hold exactly the entries (i, nq + i) */
    for (casadi_int c = 0; c < nx; c++)
      for (casadi_int k = S->jx.colind[c]; k < S->jx.colind[c + 1]; k++)
        if (S->jx.row[k] < nq && c != nq + S->jx.row[k]) {
          snprintf(err, MSG, "linear_solver 'schur' needs q' = v: d(q'_%lld)/dx_%lld is structurally nonzero",
                   S->jx.row[k], c);
          eb_free(S);
          return NULL;
        }
  S->jx_val = calloc(S->jx.nnz + 1, sizeof(double));
  S->jp_val = calloc(S->jp.nnz + 1, sizeof(double));
  S->p = calloc(np + 1, sizeof(double));
  S->ua = calloc(nu + 1, sizeof(double));
  S->ub = calloc(nu + 1, sizeof(double));
  S->u = calloc(nu + 1, sizeof(double));
  S->xdot = calloc(nx + 1, sizeof(double));
  S->pow = calloc(npow + 1, sizeof(double));
  if (SUNContext_Create(NULL, &S->ctx)) {
    snprintf(err, MSG, "SUNContext_Create failed");
    eb_free(S);
    return NULL;
  }
  S->yy = N_VNew_Serial(S->ny, S->ctx);
  S->yp = N_VNew_Serial(S->ny, S->ctx);
  S->av = N_VNew_Serial(S->ny, S->ctx);
  S->yQ = N_VNew_Serial(npow > 0 ? npow : 1, S->ctx);
  memcpy(N_VGetArrayPointer(S->av), atol, S->ny * sizeof(double));
  N_VConst(0.0, S->yy);
  N_VConst(0.0, S->yp);
  N_VConst(0.0, S->yQ);
  S->J = SUNDenseMatrix(S->ny, S->ny, S->ctx);
  S->LS = linsol == 1 ? schur_new(nq, nx, S->ny, S->ctx) : SUNLinSol_Dense(S->yy, S->J, S->ctx);
  S->mem = IDACreate(S->ctx);
  if (!S->J || !S->LS || !S->mem) {
    snprintf(err, MSG, "allocating the IDAS memory failed");
    eb_free(S);
    return NULL;
  }
  return S;
}

void eb_free(void *h) {
  Solver *S = h;
  if (!S) return;
  if (S->mem) IDAFree(&S->mem);
  if (S->LS) SUNLinSolFree(S->LS);
  if (S->J) SUNMatDestroy(S->J);
  if (S->yy) N_VDestroy(S->yy);
  if (S->yp) N_VDestroy(S->yp);
  if (S->av) N_VDestroy(S->av);
  if (S->yQ) N_VDestroy(S->yQ);
  if (S->ctx) SUNContext_Free(&S->ctx);
  free_fn(&S->rhs);
  free_fn(&S->jac);
  free(S->jx.colind);
  free(S->jx.row);
  free(S->jp.colind);
  free(S->jp.row);
  free(S->jx_val);
  free(S->jp_val);
  free(S->p);
  free(S->ua);
  free(S->ub);
  free(S->u);
  free(S->xdot);
  free(S->pow);
  free(S->z_idx);
  /* the model library stays loaded (CasADi holds it too; dlclose would only drop a reference) */
  free(S);
}

static int fail(Solver *S, int flag, double t, const char *what) {
  char *name = IDAGetReturnFlagName(flag);
  snprintf(S->msg, MSG, "%s at t = %.9g s of the %.9g s interval: %s%s%s", name ? name : "IDA_FAILURE", t, S->T,
           what, S->idas_msg[0] ? "; IDAS: " : "", S->idas_msg);
  free(name);
  return flag;
}

/* Integrate one interval: y0 (ny values), p (np), torque ua -> ub (nu each) over T s, outputs at the n_out
 * times t_out (increasing in (0, T], the last = T) into out (n_out x ny, row major: states then, with
 * power_states, the power integrals) and, without power_states, the quadratures from 0 into outq
 * (n_out x npow).  max_step: the largest step in s (0: unbounded); deadline: a CLOCK_MONOTONIC time (s) at
 * which the call ends with a residual failure (0: none).  stats (8): steps, residual evaluations,
 * linear-solver setups, error-test failures, Newton iterations, Newton convergence failures, Jacobian
 * evaluations, last order.  Returns 0, or an IDAS flag (< 0) with eb_message(h) saying where and why. */
static int run(Solver *S, const double *y0, const double *p, const double *ua, const double *ub, double T, int n_out,
               const double *t_out, double max_step, double deadline, double *out, double *outq, double *stats,
               int max_roots, double *root_t, int *root_dir, double *root_y, int *n_roots) {
  S->msg[0] = S->idas_msg[0] = 0;
  S->deadline = deadline;
  S->deadline_hit = 0;
  S->T = T;
  S->jac_error = 0;
  memcpy(S->p, p, S->np * sizeof(double));
  memcpy(S->ua, ua, S->nu * sizeof(double));
  memcpy(S->ub, ub, S->nu * sizeof(double));
  double *y = N_VGetArrayPointer(S->yy), *ypd = N_VGetArrayPointer(S->yp);
  memcpy(y, y0, S->ny * sizeof(double));
  if (eval_rhs(S, 0.0, y)) return fail(S, IDA_RES_FAIL, 0.0, "the right-hand side is not finite at the start");
  memcpy(ypd, S->xdot, S->nx * sizeof(double)); /* consistent y'(0) = g(y(0)) */
  if (S->power_states) memcpy(ypd + S->nx, S->pow, S->npow * sizeof(double));
  N_VConst(0.0, S->yQ);
  int flag;
  if (!S->initialised) {
    if ((flag = IDAInit(S->mem, resfn, 0.0, S->yy, S->yp))) return fail(S, flag, 0.0, "IDAInit");
    IDASetErrHandlerFn(S->mem, errhandler, S);
    IDASetUserData(S->mem, S);
    if ((flag = IDASVtolerances(S->mem, S->rtol, S->av))) return fail(S, flag, 0.0, "IDASVtolerances");
    if ((flag = IDASetLinearSolver(S->mem, S->LS, S->J))) return fail(S, flag, 0.0, "IDASetLinearSolver");
    IDASetJacFn(S->mem, jacfn);
    IDASetMaxNumSteps(S->mem, S->max_steps);
    if (S->maxord > 0) IDASetMaxOrd(S->mem, S->maxord);
    if (S->dcj > 0) IDASetDeltaCjLSetup(S->mem, S->dcj);
    if (!S->power_states && S->npow > 0) {
      if ((flag = IDAQuadInit(S->mem, rhsQ, S->yQ))) return fail(S, flag, 0.0, "IDAQuadInit");
      IDASetQuadErrCon(S->mem, SUNFALSE);
    }
    S->initialised = 1;
  } else {
    if ((flag = IDAReInit(S->mem, 0.0, S->yy, S->yp))) return fail(S, flag, 0.0, "IDAReInit");
    if (!S->power_states && S->npow > 0) IDAQuadReInit(S->mem, S->yQ);
  }
  IDASetMaxStep(S->mem, max_step > 0 ? max_step : 0.0);
  IDASetStopTime(S->mem, T); /* never step past the interval: the torque is linear inside it only */
  /* rootfinding only inspects the steps IDAS takes anyway: the step sequence and outputs are the same */
  if ((flag = IDARootInit(S->mem, n_roots ? 1 : 0, rootfn))) return fail(S, flag, 0.0, "IDARootInit");
  if (n_roots) *n_roots = 0;
  double tret = 0.0;
  for (int k = 0; k < n_out; k++) {
    flag = IDASolve(S->mem, t_out[k], &tret, S->yy, S->yp, IDA_NORMAL);
    while (flag == IDA_ROOT_RETURN) { /* a guard crossed zero at tret: note it (the first max_roots), go on */
      if (*n_roots < max_roots) {
        int info[1] = {0};
        IDAGetRootInfo(S->mem, info);
        root_t[*n_roots] = tret;
        root_dir[*n_roots] = info[0];
        memcpy(root_y + (long)*n_roots * S->ny, y, S->ny * sizeof(double));
      }
      ++*n_roots;
      flag = IDASolve(S->mem, t_out[k], &tret, S->yy, S->yp, IDA_NORMAL);
    }
    if (flag < 0) {
      double tc = tret;
      IDAGetCurrentTime(S->mem, &tc);
      return fail(S, flag, tc, S->deadline_hit ? "the wall-clock deadline of the run passed"
                               : S->jac_error ? "the Newton matrix lost the structure q' = v the Schur solver needs"
                                              : "the integration failed");
    }
    for (int i = 0; i < S->ny; i++)
      if (!isfinite(y[i])) return fail(S, IDA_RES_FAIL, tret, "the state became non-finite");
    memcpy(out + (long)k * S->ny, y, S->ny * sizeof(double));
    if (!S->power_states && S->npow > 0) {
      double tq;
      IDAGetQuad(S->mem, &tq, S->yQ);
      memcpy(outq + (long)k * S->npow, N_VGetArrayPointer(S->yQ), S->npow * sizeof(double));
    }
  }
  long a[7] = {0};
  int order = 0;
  IDAGetNumSteps(S->mem, &a[0]);
  IDAGetNumResEvals(S->mem, &a[1]);
  IDAGetNumLinSolvSetups(S->mem, &a[2]);
  IDAGetNumErrTestFails(S->mem, &a[3]);
  IDAGetNumNonlinSolvIters(S->mem, &a[4]);
  IDAGetNumNonlinSolvConvFails(S->mem, &a[5]);
  IDAGetNumJacEvals(S->mem, &a[6]);
  IDAGetLastOrder(S->mem, &order);
  for (int i = 0; i < 7; i++) stats[i] = (double)a[i];
  stats[7] = order;
  return 0;
}

int eb_run(void *h, const double *y0, const double *p, const double *ua, const double *ub, double T, int n_out,
           const double *t_out, double max_step, double deadline, double *out, double *outq, double *stats) {
  return run(h, y0, p, ua, ub, T, n_out, t_out, max_step, deadline, out, outq, stats, 0, NULL, NULL, NULL, NULL);
}

/* Set the guard of eb_run_roots: the nz state indices whose minimum it is.  Returns 0, or -1 (an index out
 * of range, nz < 1). */
int eb_set_guards(void *h, int nz, const int *z_idx) {
  Solver *S = h;
  if (nz < 1) return -1;
  for (int i = 0; i < nz; i++)
    if (z_idx[i] < 0 || z_idx[i] >= S->ny) return -1;
  free(S->z_idx);
  S->z_idx = malloc(nz * sizeof(int));
  memcpy(S->z_idx, z_idx, nz * sizeof(int));
  S->nz = nz;
  return 0;
}

/* eb_run with IDAS rootfinding on the guard of eb_set_guards (which must have been called): every zero
 * crossing found (in time order) gives root_t (s from the interval's start), root_dir (+1 rising, -1
 * falling) and root_y (ny values, the state on IDAS's interpolant at root_t); the first max_roots are
 * stored, *n_roots counts all. */
int eb_run_roots(void *h, const double *y0, const double *p, const double *ua, const double *ub, double T, int n_out,
                 const double *t_out, double max_step, double deadline, double *out, double *outq, double *stats,
                 int max_roots, double *root_t, int *root_dir, double *root_y, int *n_roots) {
  Solver *S = h;
  if (!S->z_idx) return fail(S, IDA_ILL_INPUT, 0.0, "eb_run_roots before eb_set_guards");
  return run(h, y0, p, ua, ub, T, n_out, t_out, max_step, deadline, out, outq, stats, max_roots, root_t, root_dir,
             root_y, n_roots);
}
