/* step_model.c: load an exported el_tensegrity model library without Python, evaluate the dynamics and
 * step the passive robot with the classical Runge-Kutta method (RK4), printing the energy.
 *
 *   el-tensegrity export DIR                  (or et.export(model, DIR) in Python)
 *   make -C examples/c                        (or: cc -O2 -o step_model step_model.c -ldl -lm)
 *   ./examples/c/step_model DIR [T [h [X0_FILE]]]
 *
 * DIR holds libel_tensegrity_model.so, p.txt (the parameter vector) and x0.txt (the initial state
 * x = [q; v]); X0_FILE replaces x0.txt.  T is the simulated time in s (default 0.05), h the step in s
 * (default 1e-4).  The torques u are zero (passive robot).
 *
 * The library is opened at run time with dlopen, so this program needs neither the header nor the library
 * when it is compiled, and one binary serves every export.  Each function F of the library has CasADi's C
 * API (see DIR/el_tensegrity_model.h): F_incref / F_decref, F_checkout / F_release (a memory slot), F_work
 * (sizes of the argument, result and work vectors), F_sparsity_in / F_sparsity_out, F_name_in / _out and
 * F(arg, res, iw, w, mem) itself.
 *
 * Output (one record per line, numbers with 17 significant digits so that they read back exactly):
 *   sizes NX NU NP
 *   xdot0 ...            ode(x0, 0, p): the time derivative of the state at x0
 *   jac_nnz N            (when the library has jac_ode) the nonzeros of d xdot / d x at x0,
 *   jac ...              in compressed-column order of jac_ode's sparsity
 *   energy T E           total energy (J) at time T, every `every` steps (kinetic + potential, model energy)
 *   xT ...               the state at the final time
 */
#include <dlfcn.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

typedef long long int casadi_int; /* the CasADi-generated code's integer type */

/* One function of the library, with its work vectors. */
typedef struct {
    const char *name;
    int (*eval)(const double **arg, double **res, casadi_int *iw, double *w, int mem);
    int (*checkout)(void);
    void (*release)(int mem);
    void (*incref)(void);
    void (*decref)(void);
    casadi_int (*n_in)(void);
    casadi_int (*n_out)(void);
    const char *(*name_in)(casadi_int i);
    const char *(*name_out)(casadi_int i);
    const casadi_int *(*sparsity_in)(casadi_int i);
    const casadi_int *(*sparsity_out)(casadi_int i);
    int (*work)(casadi_int *sz_arg, casadi_int *sz_res, casadi_int *sz_iw, casadi_int *sz_w);
    const double **arg;
    double **res;
    casadi_int *iw;
    double *w;
    int mem;
} casadi_fn;

static void die(const char *msg, const char *what) {
    fprintf(stderr, "step_model: %s%s%s\n", msg, what ? " " : "", what ? what : "");
    exit(1);
}

static void *symbol(void *lib, const char *fn, const char *suffix, int required) {
    char name[256];
    snprintf(name, sizeof name, "%s%s", fn, suffix);
    void *s = dlsym(lib, name);
    if (!s && required) die("missing symbol", name);
    return s;
}

/* Load F and its API from the library; returns 0 if the library has no F (and required is 0). */
static int fn_load(casadi_fn *f, void *lib, const char *name, int required) {
    memset(f, 0, sizeof *f);
    f->name = name;
    f->eval = (int (*)(const double **, double **, casadi_int *, double *, int))symbol(lib, name, "", required);
    if (!f->eval) return 0;
    f->checkout = (int (*)(void))symbol(lib, name, "_checkout", 1);
    f->release = (void (*)(int))symbol(lib, name, "_release", 1);
    f->incref = (void (*)(void))symbol(lib, name, "_incref", 1);
    f->decref = (void (*)(void))symbol(lib, name, "_decref", 1);
    f->n_in = (casadi_int (*)(void))symbol(lib, name, "_n_in", 1);
    f->n_out = (casadi_int (*)(void))symbol(lib, name, "_n_out", 1);
    f->name_in = (const char *(*)(casadi_int))symbol(lib, name, "_name_in", 1);
    f->name_out = (const char *(*)(casadi_int))symbol(lib, name, "_name_out", 1);
    f->sparsity_in = (const casadi_int *(*)(casadi_int))symbol(lib, name, "_sparsity_in", 1);
    f->sparsity_out = (const casadi_int *(*)(casadi_int))symbol(lib, name, "_sparsity_out", 1);
    f->work = (int (*)(casadi_int *, casadi_int *, casadi_int *, casadi_int *))symbol(lib, name, "_work", 1);
    casadi_int sz_arg, sz_res, sz_iw, sz_w;
    f->incref();
    if (f->work(&sz_arg, &sz_res, &sz_iw, &sz_w)) die("work sizes failed for", name);
    f->arg = calloc(sz_arg > 0 ? sz_arg : 1, sizeof *f->arg);
    f->res = calloc(sz_res > 0 ? sz_res : 1, sizeof *f->res);
    f->iw = calloc(sz_iw > 0 ? sz_iw : 1, sizeof *f->iw);
    f->w = calloc(sz_w > 0 ? sz_w : 1, sizeof *f->w);
    if (!f->arg || !f->res || !f->iw || !f->w) die("out of memory for", name);
    f->mem = f->checkout();
    return 1;
}

static void fn_free(casadi_fn *f) {
    if (!f->eval) return;
    f->release(f->mem);
    f->decref();
    free(f->arg); free(f->res); free(f->iw); free(f->w);
}

/* Number of nonzeros of a CasADi sparsity pattern {nrow, ncol, colind[ncol+1], row[nnz]} (dense: {nrow, ncol, 1}). */
static casadi_int nnz(const casadi_int *sp) {
    casadi_int nrow = sp[0], ncol = sp[1];
    if (sp[2] == 1) return nrow * ncol; /* compact dense form (a general pattern's colind starts with 0) */
    return sp[2 + ncol];                /* colind[ncol] */
}

/* Index of the input / output called `name`, or die. */
static casadi_int index_in(const casadi_fn *f, const char *name) {
    for (casadi_int i = 0; i < f->n_in(); ++i) if (!strcmp(f->name_in(i), name)) return i;
    die("no input of that name:", name);
    return -1;
}
static casadi_int index_out(const casadi_fn *f, const char *name) {
    for (casadi_int i = 0; i < f->n_out(); ++i) if (!strcmp(f->name_out(i), name)) return i;
    die("no output of that name:", name);
    return -1;
}

/* Numbers of a p.txt / x0.txt file: the first token of each line; '#' starts a comment. */
static double *read_vector(const char *path, casadi_int *n) {
    FILE *fh = fopen(path, "r");
    if (!fh) die("cannot open", path);
    size_t cap = 64, len = 0;
    double *v = malloc(cap * sizeof *v);
    char line[4096];
    while (fgets(line, sizeof line, fh)) {
        char *hash = strchr(line, '#');
        if (hash) *hash = 0;
        char *end;
        double x = strtod(line, &end);
        if (end == line) continue; /* blank or comment line */
        if (len == cap) v = realloc(v, (cap *= 2) * sizeof *v);
        v[len++] = x;
    }
    fclose(fh);
    *n = (casadi_int)len;
    return v;
}

static void print_vector(const char *tag, const double *v, casadi_int n) {
    printf("%s", tag);
    for (casadi_int i = 0; i < n; ++i) printf(" %.17g", v[i]);
    printf("\n");
}

/* xdot = ode(x, u, p) */
static void rhs(casadi_fn *ode, const double *x, const double *u, const double *p, double *xdot) {
    ode->arg[0] = x; ode->arg[1] = u; ode->arg[2] = p;
    ode->res[0] = xdot;
    if (ode->eval(ode->arg, ode->res, ode->iw, ode->w, ode->mem)) die("evaluation failed:", ode->name);
}

int main(int argc, char **argv) {
    if (argc < 2) {
        fprintf(stderr, "usage: %s EXPORT_DIR [T [h [X0_FILE]]]\n", argv[0]);
        return 2;
    }
    const char *dir = argv[1];
    double T = argc > 2 ? atof(argv[2]) : 0.05, h = argc > 3 ? atof(argv[3]) : 1e-4;
    if (!(T >= 0) || !(h > 0)) die("T must be >= 0 and h > 0", NULL);
    char path[4096];
    snprintf(path, sizeof path, "%s/libel_tensegrity_model.so", dir);
    void *lib = dlopen(path, RTLD_NOW | RTLD_LOCAL);
    if (!lib) die("dlopen failed:", dlerror());

    casadi_fn ode, energy, jac;
    fn_load(&ode, lib, "ode", 1);
    fn_load(&energy, lib, "energy", 1);
    int have_jac = fn_load(&jac, lib, "jac_ode", 0);

    /* sizes from the sparsity of ode's inputs x, u, p (all dense column vectors) */
    casadi_int nx = nnz(ode.sparsity_in(index_in(&ode, "x")));
    casadi_int nu = nnz(ode.sparsity_in(index_in(&ode, "u")));
    casadi_int np = nnz(ode.sparsity_in(index_in(&ode, "p")));
    casadi_int nq = nx / 2;
    casadi_int i_total = index_out(&energy, "total");

    casadi_int n;
    snprintf(path, sizeof path, "%s/p.txt", dir);
    double *p = read_vector(path, &n);
    if (n != np) die("p.txt does not hold as many values as the input p of ode", NULL);
    if (argc > 4) snprintf(path, sizeof path, "%s", argv[4]);
    else snprintf(path, sizeof path, "%s/x0.txt", dir);
    double *x = read_vector(path, &n);
    if (n != nx) die("the initial state does not hold as many values as the input x of ode:", path);
    double *u = calloc(nu > 0 ? nu : 1, sizeof *u); /* passive: no motor torque */
    printf("sizes %lld %lld %lld\n", nx, nu, np);

    double *k1 = malloc(nx * sizeof *k1), *k2 = malloc(nx * sizeof *k2), *k3 = malloc(nx * sizeof *k3),
           *k4 = malloc(nx * sizeof *k4), *xs = malloc(nx * sizeof *xs);
    rhs(&ode, x, u, p, k1);
    print_vector("xdot0", k1, nx);

    if (have_jac) { /* d xdot / d x at x0: output jac_xdot_x, a sparse matrix in compressed-column order */
        casadi_int o = index_out(&jac, "jac_xdot_x");
        casadi_int nz = nnz(jac.sparsity_out(o));
        double *J = calloc(nz > 0 ? nz : 1, sizeof *J);
        for (casadi_int i = 0; i < jac.n_in(); ++i) jac.arg[i] = NULL; /* NULL input: zeros */
        jac.arg[index_in(&jac, "x")] = x;
        jac.arg[index_in(&jac, "u")] = u;
        jac.arg[index_in(&jac, "p")] = p;
        jac.arg[index_in(&jac, "out_xdot")] = k1; /* the nominal output (not used by this Jacobian) */
        for (casadi_int i = 0; i < jac.n_out(); ++i) jac.res[i] = NULL; /* NULL output: not wanted */
        jac.res[o] = J;
        if (jac.eval(jac.arg, jac.res, jac.iw, jac.w, jac.mem)) die("evaluation failed:", "jac_ode");
        printf("jac_nnz %lld\n", nz);
        print_vector("jac", J, nz);
        free(J);
    }

    double e_out[1];
    casadi_int n_steps = (casadi_int)(T / h + 0.5), every = n_steps / 10 > 0 ? n_steps / 10 : 1;
    for (casadi_int k = 0; k <= n_steps; ++k) {
        if (k % every == 0 || k == n_steps) {
            for (casadi_int i = 0; i < energy.n_out(); ++i) energy.res[i] = NULL;
            energy.arg[0] = x; energy.arg[1] = x + nq; energy.arg[2] = p; /* q, v, p */
            energy.res[i_total] = e_out;
            if (energy.eval(energy.arg, energy.res, energy.iw, energy.w, energy.mem)) die("evaluation failed:", "energy");
            printf("energy %.17g %.17g\n", k * h, e_out[0]);
        }
        if (k == n_steps) break;
        /* RK4: x += h/6 (k1 + 2 k2 + 2 k3 + k4) */
        rhs(&ode, x, u, p, k1);
        for (casadi_int i = 0; i < nx; ++i) xs[i] = x[i] + 0.5 * h * k1[i];
        rhs(&ode, xs, u, p, k2);
        for (casadi_int i = 0; i < nx; ++i) xs[i] = x[i] + 0.5 * h * k2[i];
        rhs(&ode, xs, u, p, k3);
        for (casadi_int i = 0; i < nx; ++i) xs[i] = x[i] + h * k3[i];
        rhs(&ode, xs, u, p, k4);
        for (casadi_int i = 0; i < nx; ++i) x[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
    }
    print_vector("xT", x, nx);

    fn_free(&ode); fn_free(&energy); fn_free(&jac);
    free(k1); free(k2); free(k3); free(k4); free(xs); free(x); free(p); free(u);
    dlclose(lib);
    return 0;
}
