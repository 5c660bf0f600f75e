// HPIPM through its own OCP QP interface on the problems `bench mpc` exports
// (team-mpc/src/backend/export.rs says the format): per part, per stage, the
// MPC's own states (with its previous inputs) and inputs, one-entry rows as
// bounds, the others as general rows, each soft row as HPIPM's soft
// constraint priced as ours. x_0 is eliminated (stage 0 has no states), as
// acados does. The workspace is made once; only d_ocp_qp_ipm_solve is timed.
//
// usage: hpipm_peer DIR TICKS MODE TOL WARM [MU0 [SIDES]]
//   MODE speed|balance|robust; TOL tol_stat (tol_eq, tol_ineq, tol_comp =
//   TOL/100, HPIPM's own ratio), or 0 for the mode's defaults; WARM 0 cold, 1
//   the last answer's primal, 2 primal and dual (HPIPM's warm_start), 3 the
//   primal shifted one stage on; MU0 the first barrier (0: the mode's);
//   SIDES 0 a one-sided row's other side masked (the default), 1 that side a
//   real bound NO_SIDE away (how much the masks save).
// Prints JSON: per tick its time (us, all parts), iterations (the most of
// any part), status (the worst), first input in the model's input order.

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "hpipm_d_ocp_qp.h"
#include "hpipm_d_ocp_qp_dim.h"
#include "hpipm_d_ocp_qp_ipm.h"
#include "hpipm_d_ocp_qp_sol.h"

#define MAX_PARTS 4
#define ROW_MAX 5
#define NO_SIDE 1e4 // a masked side's value (the mask makes it inert)
static int far_sides = 0; // SIDES 1: no masks, the missing sides NO_SIDE away

static void die(const char *what) {
    fprintf(stderr, "hpipm_peer: %s\n", what);
    exit(2);
}

static void *zalloc(size_t n) {
    void *p = calloc(1, n ? n : 1);
    if (!p) die("out of memory");
    return p;
}

// How a row reaches HPIPM: a bound (which stage variable, which side) or a
// general row (its index among the stage's general rows).
typedef struct {
    int len, soft, idx[ROW_MAX];
    int box;     // 1: bound on one variable; 0: general row
    int var;     // bound: index in [u; x] of the stage (HPIPM's order)
    int upper;   // bound: 1 an upper bound (coef > 0), 0 a lower one
    int slot;    // bound: which bound of the stage; general: which row
} Row;

typedef struct {
    int nx, nu, n, inputs[8];
    double l1, l2;
    int *rows_of;  // per stage
    Row **rows;    // per stage
    // HPIPM's dimensions per stage.
    int *hnx, *hnu, *nbx, *nbu, *ng, *nsbx, *nsbu, *nsg;
    int **bvar;      // per stage: bound slot -> variable in [u; x]
    int **bsoft;     // per stage: bound slot soft?
    int **gsoft;     // per stage: general row soft?
    struct d_ocp_qp_dim dim;
    struct d_ocp_qp qp;
    struct d_ocp_qp_sol sol;
    struct d_ocp_qp_ipm_arg arg;
    struct d_ocp_qp_ipm_ws ws;
    FILE *values;
    size_t per_tick;
    double *buf;
} Part;

static int read_int(FILE *f) {
    int v;
    if (fscanf(f, "%d", &v) != 1) die("shape: expected an integer");
    return v;
}

// The bounds and general rows of one stage: one-entry rows become bounds,
// at most one upper and one lower per variable with the same softness.
static void classify(Part *p, int k, const double *coef0) {
    int nr = p->rows_of[k], hnx = p->hnx[k], hnu = p->hnu[k];
    int nv = hnx + hnu;
    int *up = zalloc(sizeof(int) * nv), *lo = zalloc(sizeof(int) * nv);
    int *slot_of = zalloc(sizeof(int) * nv), *soft_of = zalloc(sizeof(int) * nv);
    for (int v = 0; v < nv; v++) slot_of[v] = -1;
    int nb = 0, ng = 0;
    p->bvar[k] = zalloc(sizeof(int) * (nr + 1));
    p->bsoft[k] = zalloc(sizeof(int) * (nr + 1));
    p->gsoft[k] = zalloc(sizeof(int) * (nr + 1));
    for (int r = 0; r < nr; r++) {
        Row *row = &p->rows[k][r];
        double c = coef0[r * ROW_MAX];
        row->box = 0;
        if (row->len == 1 && c != 0.0) {
            int j = row->idx[0];
            // HPIPM orders a stage's variables [u; x].
            int v = j < p->nx ? hnu + j : j - p->nx;
            int upper = c > 0.0;
            int *side = upper ? up : lo;
            if (!side[v] && (slot_of[v] < 0 || soft_of[v] == row->soft)) {
                side[v] = 1;
                if (slot_of[v] < 0) {
                    slot_of[v] = nb;
                    soft_of[v] = row->soft;
                    p->bvar[k][nb] = v;
                    p->bsoft[k][nb] = row->soft;
                    nb++;
                }
                row->box = 1;
                row->var = v;
                row->upper = upper;
                row->slot = slot_of[v];
            }
        }
        if (!row->box) {
            row->slot = ng;
            p->gsoft[k][ng] = row->soft;
            ng++;
        }
    }
    // HPIPM wants a stage's u bounds before its x bounds: renumber.
    int nbu = 0, nbx = 0, *order = zalloc(sizeof(int) * (nb + 1));
    int *newvar = zalloc(sizeof(int) * (nb + 1)), *newsoft = zalloc(sizeof(int) * (nb + 1));
    for (int b = 0; b < nb; b++) if (p->bvar[k][b] < hnu) order[b] = nbu++;
    for (int b = 0; b < nb; b++) if (p->bvar[k][b] >= hnu) order[b] = nbu + nbx++;
    for (int b = 0; b < nb; b++) {
        newvar[order[b]] = p->bvar[k][b];
        newsoft[order[b]] = p->bsoft[k][b];
    }
    memcpy(p->bvar[k], newvar, sizeof(int) * nb);
    memcpy(p->bsoft[k], newsoft, sizeof(int) * nb);
    for (int r = 0; r < nr; r++)
        if (p->rows[k][r].box) p->rows[k][r].slot = order[p->rows[k][r].slot];
    p->nbu[k] = nbu;
    p->nbx[k] = nbx;
    p->ng[k] = ng;
    p->nsbu[k] = p->nsbx[k] = p->nsg[k] = 0;
    for (int b = 0; b < nb; b++)
        if (p->bsoft[k][b]) (b < nbu ? p->nsbu[k]++ : p->nsbx[k]++);
    for (int g = 0; g < ng; g++) p->nsg[k] += p->gsoft[k][g];
    free(up); free(lo); free(slot_of); free(soft_of); free(order); free(newvar); free(newsoft);
}

static void read_shape(Part *p, FILE *f) {
    p->nx = read_int(f);
    p->nu = read_int(f);
    p->n = read_int(f);
    if (p->nu > 8) die("shape: too many inputs");
    for (int j = 0; j < p->nu; j++) p->inputs[j] = read_int(f);
    if (fscanf(f, "%lf %lf", &p->l1, &p->l2) != 2) die("shape: slack prices");
    int n = p->n;
    p->rows_of = zalloc(sizeof(int) * (n + 1));
    p->rows = zalloc(sizeof(Row *) * (n + 1));
    for (int k = 0; k <= n; k++) {
        int nr = p->rows_of[k] = read_int(f);
        p->rows[k] = zalloc(sizeof(Row) * (nr + 1));
        for (int r = 0; r < nr; r++) {
            Row *row = &p->rows[k][r];
            row->len = read_int(f);
            row->soft = read_int(f);
            if (row->len > ROW_MAX) die("shape: row too long");
            for (int e = 0; e < row->len; e++) row->idx[e] = read_int(f);
        }
    }
    size_t nx = p->nx, nu = p->nu;
    p->per_tick = nx + n * (nx * nx + nx * nu + 3 * nx + nu * nu + nu + nu * nx);
    for (int k = 0; k <= n; k++)
        for (int r = 0; r < p->rows_of[k]; r++) p->per_tick += p->rows[k][r].len + 1;
}

// Offsets into one tick's values.
static const double *stage_data(const Part *p, int k) {
    size_t nx = p->nx, nu = p->nu;
    return p->buf + nx + k * (nx * nx + nx * nu + 3 * nx + nu * nu + nu + nu * nx);
}

static const double *rows_data(const Part *p) { return stage_data(p, p->n); }

static int read_tick(Part *p) {
    return fread(p->buf, sizeof(double), p->per_tick, p->values) == p->per_tick;
}

// Each row's coefficients of this tick, padded to ROW_MAX per row.
static void row_coefs(const Part *p, int k, double *coef, double *h) {
    const double *d = rows_data(p);
    for (int s = 0; s < k; s++)
        for (int r = 0; r < p->rows_of[s]; r++) d += p->rows[s][r].len + 1;
    for (int r = 0; r < p->rows_of[k]; r++) {
        const Row *row = &p->rows[k][r];
        for (int e = 0; e < row->len; e++) coef[r * ROW_MAX + e] = d[e];
        h[r] = d[row->len];
        d += row->len + 1;
    }
}

static void setup(Part *p, enum hpipm_mode mode, double tol, int warm, double mu0) {
    int n = p->n;
    p->hnx = zalloc(sizeof(int) * (n + 1));
    p->hnu = zalloc(sizeof(int) * (n + 1));
    p->nbx = zalloc(sizeof(int) * (n + 1));
    p->nbu = zalloc(sizeof(int) * (n + 1));
    p->ng = zalloc(sizeof(int) * (n + 1));
    p->nsbx = zalloc(sizeof(int) * (n + 1));
    p->nsbu = zalloc(sizeof(int) * (n + 1));
    p->nsg = zalloc(sizeof(int) * (n + 1));
    p->bvar = zalloc(sizeof(int *) * (n + 1));
    p->bsoft = zalloc(sizeof(int *) * (n + 1));
    p->gsoft = zalloc(sizeof(int *) * (n + 1));
    for (int k = 0; k <= n; k++) {
        p->hnx[k] = k == 0 ? 0 : p->nx;
        p->hnu[k] = k == n ? 0 : p->nu;
        int nr = p->rows_of[k];
        double *coef = zalloc(sizeof(double) * ROW_MAX * (nr + 1)), *h = zalloc(sizeof(double) * (nr + 1));
        row_coefs(p, k, coef, h);
        classify(p, k, coef);
        free(coef);
        free(h);
    }
    void *m = zalloc(d_ocp_qp_dim_memsize(n));
    d_ocp_qp_dim_create(n, &p->dim, m);
    d_ocp_qp_dim_set_all(p->hnx, p->hnu, p->nbx, p->nbu, p->ng, p->nsbx, p->nsbu, p->nsg, &p->dim);
    d_ocp_qp_create(&p->dim, &p->qp, zalloc(d_ocp_qp_memsize(&p->dim)));
    d_ocp_qp_sol_create(&p->dim, &p->sol, zalloc(d_ocp_qp_sol_memsize(&p->dim)));
    d_ocp_qp_ipm_arg_create(&p->dim, &p->arg, zalloc(d_ocp_qp_ipm_arg_memsize(&p->dim)));
    d_ocp_qp_ipm_arg_set_default(mode, &p->arg);
    int iter_max = 200;
    d_ocp_qp_ipm_arg_set_iter_max(&iter_max, &p->arg);
    if (tol > 0) {
        double small = tol * 1e-2;
        d_ocp_qp_ipm_arg_set_tol_stat(&tol, &p->arg);
        d_ocp_qp_ipm_arg_set_tol_eq(&small, &p->arg);
        d_ocp_qp_ipm_arg_set_tol_ineq(&small, &p->arg);
        d_ocp_qp_ipm_arg_set_tol_comp(&small, &p->arg);
    }
    if (mu0 > 0) d_ocp_qp_ipm_arg_set_mu0(&mu0, &p->arg);
    int ws = warm == 3 ? 1 : warm;
    d_ocp_qp_ipm_arg_set_warm_start(&ws, &p->arg);
    d_ocp_qp_ipm_ws_create(&p->dim, &p->arg, &p->ws, zalloc(d_ocp_qp_ipm_ws_memsize(&p->dim, &p->arg)));
    // Structure: bound indices, slack indices, masks (one-sided rows).
    for (int k = 0; k <= n; k++) {
        int nbu = p->nbu[k], nbx = p->nbx[k], ng = p->ng[k], hnu = p->hnu[k];
        int *ibu = zalloc(sizeof(int) * (nbu + 1)), *ibx = zalloc(sizeof(int) * (nbx + 1));
        for (int b = 0; b < nbu; b++) ibu[b] = p->bvar[k][b];
        for (int b = 0; b < nbx; b++) ibx[b] = p->bvar[k][nbu + b] - hnu;
        d_ocp_qp_set_idxbu(k, ibu, &p->qp);
        d_ocp_qp_set_idxbx(k, ibx, &p->qp);
        int ns = p->nsbu[k] + p->nsbx[k] + p->nsg[k], s = 0;
        int *idxs = zalloc(sizeof(int) * (ns + 1));
        for (int b = 0; b < nbu + nbx; b++) if (p->bsoft[k][b]) idxs[s++] = b;
        for (int g = 0; g < ng; g++) if (p->gsoft[k][g]) idxs[s++] = nbu + nbx + g;
        d_ocp_qp_set_idxs(k, idxs, &p->qp);
        double *z = zalloc(sizeof(double) * (ns + 1)), *zz = zalloc(sizeof(double) * (ns + 1));
        double *zero = zalloc(sizeof(double) * (ns + 1));
        for (int i = 0; i < ns; i++) { z[i] = p->l1; zz[i] = p->l2; }
        d_ocp_qp_set_Zl(k, zz, &p->qp);
        d_ocp_qp_set_Zu(k, zz, &p->qp);
        d_ocp_qp_set_zl(k, z, &p->qp);
        d_ocp_qp_set_zu(k, z, &p->qp);
        d_ocp_qp_set_lls(k, zero, &p->qp);
        d_ocp_qp_set_lus(k, zero, &p->qp);
        free(ibu); free(ibx); free(idxs); free(z); free(zz); free(zero);
    }
}

// Stage k's bounds and general rows of this tick.
static void load_rows(Part *p, int k) {
    int nr = p->rows_of[k], nbu = p->nbu[k], nbx = p->nbx[k], ng = p->ng[k];
    int nb = nbu + nbx, hnx = p->hnx[k], hnu = p->hnu[k];
    double *coef = zalloc(sizeof(double) * ROW_MAX * (nr + 1)), *h = zalloc(sizeof(double) * (nr + 1));
    row_coefs(p, k, coef, h);
    double *lb = zalloc(sizeof(double) * (nb + 1)), *ub = zalloc(sizeof(double) * (nb + 1));
    double *lbm = zalloc(sizeof(double) * (nb + 1)), *ubm = zalloc(sizeof(double) * (nb + 1));
    double *lg = zalloc(sizeof(double) * (ng + 1)), *ug = zalloc(sizeof(double) * (ng + 1));
    double *lgm = zalloc(sizeof(double) * (ng + 1)), *ugm = zalloc(sizeof(double) * (ng + 1));
    double *cm = zalloc(sizeof(double) * (ng * hnx + 1)), *dm = zalloc(sizeof(double) * (ng * hnu + 1));
    double side = far_sides ? 1.0 : 0.0;
    for (int b = 0; b < nb; b++) { lb[b] = -NO_SIDE; ub[b] = NO_SIDE; lbm[b] = ubm[b] = side; }
    for (int g = 0; g < ng; g++) { lg[g] = -NO_SIDE; ug[g] = NO_SIDE; lgm[g] = ugm[g] = side; }
    for (int r = 0; r < nr; r++) {
        const Row *row = &p->rows[k][r];
        const double *c = coef + r * ROW_MAX;
        if (row->box) {
            if ((c[0] > 0.0) != row->upper || c[0] == 0.0) die("a bound's coefficient changed sign");
            if (row->upper) { ub[row->slot] = h[r] / c[0]; ubm[row->slot] = 1.0; }
            else { lb[row->slot] = h[r] / c[0]; lbm[row->slot] = 1.0; }
            continue;
        }
        int g = row->slot;
        for (int e = 0; e < row->len; e++) {
            int j = row->idx[e];
            if (j < p->nx) cm[j * ng + g] += c[e];
            else dm[(j - p->nx) * ng + g] += c[e];
        }
        ug[g] = h[r];
        ugm[g] = 1.0;
    }
    d_ocp_qp_set_lbu(k, lb, &p->qp);
    d_ocp_qp_set_ubu(k, ub, &p->qp);
    d_ocp_qp_set_lbu_mask(k, lbm, &p->qp);
    d_ocp_qp_set_ubu_mask(k, ubm, &p->qp);
    d_ocp_qp_set_lbx(k, lb + nbu, &p->qp);
    d_ocp_qp_set_ubx(k, ub + nbu, &p->qp);
    d_ocp_qp_set_lbx_mask(k, lbm + nbu, &p->qp);
    d_ocp_qp_set_ubx_mask(k, ubm + nbu, &p->qp);
    d_ocp_qp_set_C(k, cm, &p->qp);
    d_ocp_qp_set_D(k, dm, &p->qp);
    d_ocp_qp_set_lg(k, lg, &p->qp);
    d_ocp_qp_set_ug(k, ug, &p->qp);
    d_ocp_qp_set_lg_mask(k, lgm, &p->qp);
    d_ocp_qp_set_ug_mask(k, ugm, &p->qp);
    free(coef); free(h); free(lb); free(ub); free(lbm); free(ubm);
    free(lg); free(ug); free(lgm); free(ugm); free(cm); free(dm);
}

// This tick's data into HPIPM's QP (not timed).
static void load(Part *p) {
    int n = p->n, nx = p->nx, nu = p->nu;
    double *tmp = zalloc(sizeof(double) * (nx * nx + nx * nu + 2 * nx + 64));
    const double *x0 = p->buf;
    for (int k = 0; k <= n; k++) {
        if (k < n) {
            const double *d = stage_data(p, k);
            const double *a = d, *b = a + nx * nx, *c = b + nx * nu;
            const double *r_mat = c + 3 * nx, *r = r_mat + nu * nu, *s = r + nu;
            d_ocp_qp_set_B(k, (double *)b, &p->qp);
            if (k == 0) {
                // b_0 = A x_0 + c_0; r_0 = r + S x_0 (x_0 is not a variable).
                for (int i = 0; i < nx; i++) {
                    tmp[i] = c[i];
                    for (int j = 0; j < nx; j++) tmp[i] += a[j * nx + i] * x0[j];
                }
                d_ocp_qp_set_b(0, tmp, &p->qp);
                for (int i = 0; i < nu; i++) {
                    tmp[i] = r[i];
                    for (int j = 0; j < nx; j++) tmp[i] += s[j * nu + i] * x0[j];
                }
                d_ocp_qp_set_r(0, tmp, &p->qp);
            } else {
                d_ocp_qp_set_A(k, (double *)a, &p->qp);
                d_ocp_qp_set_b(k, (double *)c, &p->qp);
                d_ocp_qp_set_r(k, (double *)r, &p->qp);
                d_ocp_qp_set_S(k, (double *)s, &p->qp);
            }
            d_ocp_qp_set_R(k, (double *)r_mat, &p->qp);
        }
        if (k >= 1) {
            // The cost of x_k is stored with stage k-1.
            const double *d = stage_data(p, k - 1);
            const double *qd = d + nx * nx + nx * nu + nx, *q = qd + nx;
            double *qm = zalloc(sizeof(double) * nx * nx);
            for (int i = 0; i < nx; i++) qm[i * nx + i] = qd[i];
            d_ocp_qp_set_Q(k, qm, &p->qp);
            d_ocp_qp_set_q(k, (double *)q, &p->qp);
            free(qm);
        }
        load_rows(p, k);
    }
    free(tmp);
}

// The last answer moved one stage on, as a warm start (WARM 3).
static void shift(Part *p) {
    int n = p->n;
    double *v = zalloc(sizeof(double) * (p->nx + p->nu + 1));
    for (int k = 0; k + 1 < n; k++) {
        d_ocp_qp_sol_get_u(k + 1, &p->sol, v);
        d_ocp_qp_sol_set_u(k, v, &p->sol);
    }
    for (int k = 1; k < n; k++) {
        d_ocp_qp_sol_get_x(k + 1, &p->sol, v);
        d_ocp_qp_sol_set_x(k, v, &p->sol);
    }
    free(v);
}

static const char *status_name(int s) {
    switch (s) {
    case 0: return "SUCCESS";
    case 1: return "MAX_ITER";
    case 2: return "MIN_STEP";
    case 3: return "NAN_SOL";
    default: return "INCONS_EQ";
    }
}

static double now_us(void) {
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return t.tv_sec * 1e6 + t.tv_nsec * 1e-3;
}

int main(int argc, char **argv) {
    if (argc < 6) die("usage: hpipm_peer DIR TICKS MODE TOL WARM [MU0 [SIDES]]");
    far_sides = argc > 7 && atoi(argv[7]) == 1;
    const char *dir = argv[1];
    int ticks = atoi(argv[2]), warm = atoi(argv[5]);
    double tol = atof(argv[4]), mu0 = argc > 6 ? atof(argv[6]) : 0.0;
    enum hpipm_mode mode = !strcmp(argv[3], "speed") ? SPEED
                         : !strcmp(argv[3], "balance") ? BALANCE
                         : !strcmp(argv[3], "robust") ? ROBUST : SPEED_ABS;
    if (!strcmp(argv[3], "speed_abs")) mode = SPEED_ABS;
    Part parts[MAX_PARTS];
    int np = 0, n_in = 0;
    char path[4096];
    for (; np < MAX_PARTS; np++) {
        snprintf(path, sizeof path, "%s/ocp%d.txt", dir, np);
        FILE *f = fopen(path, "r");
        if (!f) break;
        Part *p = &parts[np];
        memset(p, 0, sizeof *p);
        read_shape(p, f);
        fclose(f);
        for (int j = 0; j < p->nu; j++) if (p->inputs[j] + 1 > n_in) n_in = p->inputs[j] + 1;
        snprintf(path, sizeof path, "%s/ocp%d.f64", dir, np);
        p->values = fopen(path, "rb");
        if (!p->values) die("no values file");
        p->buf = zalloc(sizeof(double) * p->per_tick);
        if (!read_tick(p)) die("no first tick");
        rewind(p->values);
        setup(p, mode, tol, warm, mu0);
    }
    if (np == 0) die("no exported parts (ocp0.txt)");
    double *first = zalloc(sizeof(double) * (n_in + 1) * ticks);
    double *times = zalloc(sizeof(double) * ticks);
    int *iters = zalloc(sizeof(int) * ticks), *status = zalloc(sizeof(int) * ticks);
    double *u = zalloc(sizeof(double) * 16);
    for (int t = 0; t < ticks; t++) {
        for (int i = 0; i < np; i++) {
            Part *p = &parts[i];
            if (!read_tick(p)) die("fewer ticks than asked");
            load(p);
            if (warm == 3 && t > 0) shift(p);
            double t0 = now_us();
            d_ocp_qp_ipm_solve(&p->qp, &p->sol, &p->arg, &p->ws);
            times[t] += now_us() - t0;
            int it, st;
            d_ocp_qp_ipm_get_iter(&p->ws, &it);
            d_ocp_qp_ipm_get_status(&p->ws, &st);
            if (it > iters[t]) iters[t] = it;
            if (st > status[t]) status[t] = st;
            d_ocp_qp_sol_get_u(0, &p->sol, u);
            for (int j = 0; j < p->nu; j++) first[t * n_in + p->inputs[j]] = u[j];
        }
    }
    printf("{\"parts\": %d, \"times_us\": [", np);
    for (int t = 0; t < ticks; t++) printf("%s%.3f", t ? ", " : "", times[t]);
    printf("], \"iterations\": [");
    for (int t = 0; t < ticks; t++) printf("%s%d", t ? ", " : "", iters[t]);
    printf("], \"statuses\": [");
    for (int t = 0; t < ticks; t++) printf("%s\"%s\"", t ? ", " : "", status_name(status[t]));
    printf("], \"first_inputs\": [");
    for (int t = 0; t < ticks; t++) {
        printf("%s[", t ? ", " : "");
        for (int j = 0; j < n_in; j++) {
            double v = first[t * n_in + j];
            if (isfinite(v)) printf("%s%.17g", j ? ", " : "", v);
            else printf("%snull", j ? ", " : "");
        }
        printf("]");
    }
    printf("]}\n");
    return 0;
}
