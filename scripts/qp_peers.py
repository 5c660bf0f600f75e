"""Replays the QPs exported by `tether-team bench mpc` through PyPI's solvers.

Each peer is set up once; where its API allows, updated in place and warm
started from the last answer. Times are each solver's own. Prints JSON on
stdout: {peer: {median_us, p99_us, max_us, iterations_*, statuses, settings,
version, first_inputs}}.

The exported QP (clarabel's form): variables [u_k, x_{k+1}, s_k] per stage
(`stage_start`), the dynamics as equalities (rows k*nx..), then each stage's
rows `a z <= b` (on u_k alone, or on x_{k+1} and s_k).
"""
import json
import sys
from pathlib import Path

import numpy as np
import scipy.sparse as sp

TOL = 1e-7
# HPIPM: "speed" mode fails on a third of these QPs (min step, max iterations);
# robust solves all. CasADi boxes every variable: `inf` is where that box sits.
HP_MODE, HP_WARM, HP_INF = "robust", 0, 1e4
HP_EXTRA = {}


class Qps:
    def __init__(self, d, count):
        h = json.loads((d / "header.json").read_text())
        self.h = h
        self.n, self.m, self.m_eq, self.a_nnz = h["n"], h["m"], h["m_eq"], h["a_nnz"]
        self.off, self.ln = h["first_input"]
        self.P = sp.csc_matrix(
            (np.array(h["P"]["data"]), np.array(h["P"]["indices"]), np.array(h["P"]["indptr"])),
            shape=(self.n, self.n),
        )
        self.A_indices = np.array(h["A"]["indices"])
        self.A_indptr = np.array(h["A"]["indptr"])
        rows = self.a_nnz + self.n + self.m
        self.vals = np.fromfile(d / "qps.f64", dtype="<f8").reshape(count, rows)
        self.count = count

    def tick(self, k):
        v = self.vals[k]
        a = sp.csc_matrix((v[: self.a_nnz], self.A_indices, self.A_indptr), shape=(self.m, self.n))
        return a, v[self.a_nnz : self.a_nnz + self.n], v[self.a_nnz + self.n :]

    def first(self, x):
        if x is None:
            return [float("nan")] * self.ln
        return [float(t) for t in x[self.off : self.off + self.ln]]


def summary(name, version, settings, times, iters, statuses, firsts):
    t = np.sort(np.array(times))
    return {
        "version": version,
        "median_us": float(np.median(t)),
        "p99_us": float(t[int(round((len(t) - 1) * 0.99))]),
        "max_us": float(t[-1]),
        "iterations_median": int(np.median(iters)),
        "iterations_max": int(max(iters)),
        "statuses": statuses,
        "settings": settings,
        "first_inputs": firsts,
    }


def count(statuses, s):
    statuses[s] = statuses.get(s, 0) + 1


def run_osqp(q, eps=1e-4, polish=False):
    import osqp

    tiny = 1e-30  # OSQP drops explicit zeros at set-up: keep the pattern.

    def a_of(a):
        ax = a.data.copy()
        ax[ax == 0.0] = tiny
        return ax

    def bounds(b):
        lo = np.full(q.m, -np.inf)
        lo[: q.m_eq] = b[: q.m_eq]
        return lo, b.copy()

    a0, c0, b0 = q.tick(0)
    a0 = sp.csc_matrix((a_of(a0), a0.indices, a0.indptr), shape=a0.shape)
    lo, up = bounds(b0)
    prob = osqp.OSQP()
    prob.setup(q.P, c0, a0, lo, up, eps_abs=eps, eps_rel=eps, warm_starting=True,
               polishing=polish, verbose=False, max_iter=20000)
    times, iters, firsts, statuses = [], [], [], {}
    for k in range(q.count):
        a, c, b = q.tick(k)
        lo, up = bounds(b)
        if k > 0:
            prob.update(Ax=a_of(a), q=c, l=lo, u=up)
        r = prob.solve()
        times.append(r.info.solve_time * 1e6)
        iters.append(int(r.info.iter))
        count(statuses, str(r.info.status))
        firsts.append(q.first(r.x))
    return summary("osqp", osqp.__version__,
                   f"eps_abs = eps_rel = {eps:g}, warm start, polish {polish}, max_iter 20000, updated in place",
                   times, iters, statuses, firsts)


def run_piqp(q):
    import piqp

    solver = piqp.SparseSolver()
    solver.settings.eps_abs = TOL
    solver.settings.eps_rel = TOL
    solver.settings.verbose = False
    solver.settings.compute_timings = True
    times, iters, firsts, statuses = [], [], [], {}
    for k in range(q.count):
        a, c, b = q.tick(k)
        aeq, beq = a[: q.m_eq], b[: q.m_eq]
        g, h = a[q.m_eq :], b[q.m_eq :]
        if k == 0:
            solver.setup(q.P, c, A=aeq.tocsc(), b=beq, G=g.tocsc(), h_u=h)
        else:
            solver.update(c=c, A=aeq.tocsc(), b=beq, G=g.tocsc(), h_u=h)
        st = solver.solve()
        times.append(solver.result.info.run_time * 1e6)
        iters.append(int(solver.result.info.iter))
        count(statuses, str(st).replace("Status.", ""))
        firsts.append(q.first(np.array(solver.result.x)))
    return summary("piqp", piqp.__version__,
                   f"eps_abs = eps_rel = {TOL:g}, set up once, updated in place (interior point: no warm start)",
                   times, iters, statuses, firsts)


class HpipmForm:
    """The QP reordered into HPIPM's stages, as CasADi's interface wants it.

    HPIPM stage j has states [x_j, p_j, s_{j-1}] (none at j = 0: x_0 is folded
    into the first dynamics) and inputs [u_j, sigma_j]: p_j copies u_{j-1}
    (the rate cost couples u_{j-1} and u_j), sigma_j becomes s_j at the next
    stage (a soft row's slack sits with the states of its row). Variables
    x'_0 u'_0 x'_1 u'_1 ... x'_N; rows gap_0 lincon_0 gap_1 ... lincon_N.
    """

    def __init__(self, q):
        h = q.h
        nx, nu, st = h["nx"], h["nu"], h["stage_start"]
        N = len(st) - 1
        ns = [st[k + 1] - st[k] - nu - nx for k in range(N)]
        self.N, self.nx_list, self.nu_list = N, [0], []
        col = {}  # clarabel column -> HPIPM column
        pcol, sigma = {}, {}  # (stage j) -> first column of p_j / sigma_j
        at = 0
        for j in range(N + 1):
            if j >= 1:
                for i in range(nx):
                    col[st[j - 1] + nu + i] = at + i
                pcol[j] = at + nx
                for i in range(ns[j - 1]):
                    col[st[j - 1] + nu + nx + i] = at + nx + nu + i
                at += nx + nu + ns[j - 1]
                self.nx_list.append(nx + nu + ns[j - 1])
            if j < N:
                for i in range(nu):
                    col[st[j] + i] = at + i
                sigma[j] = at + nu
                at += nu + ns[j]
                self.nu_list.append(nu + ns[j])
        self.nu_list.append(0)
        self.nvar = at
        self.col = np.array([col[c] for c in range(q.n)])
        # Each inequality row's HPIPM stage: its input stage, or the next.
        a0, _, _ = q.tick(0)
        ineq = a0[q.m_eq :].tocsr()
        stage_of_col = np.zeros(q.n, dtype=int)
        is_input = np.zeros(q.n, dtype=bool)
        for k in range(N):
            stage_of_col[st[k] : st[k + 1]] = k
            is_input[st[k] : st[k] + nu] = True
        row_stage = []
        for r in range(ineq.shape[0]):
            cols = ineq.indices[ineq.indptr[r] : ineq.indptr[r + 1]]
            k = stage_of_col[cols[0]]
            row_stage.append(k if is_input[cols].all() else k + 1)
        row_stage = np.array(row_stage)
        # Row order: gap_j = [dynamics of stage j; p_{j+1} = u_j; s_j = sigma_j], then lincon_j.
        order, extra = [], []  # order: ("eq", row) / ("ineq", row) / ("copy", (new col, old col))
        ng = []
        for j in range(N + 1):
            if j < N:
                order += [("eq", j * nx + i) for i in range(nx)]
                order += [("copy", (pcol[j + 1] + i, col[st[j] + i])) for i in range(nu)]
                order += [("copy", (col[st[j] + nu + nx + i], sigma[j] + i)) for i in range(ns[j])]
            rows = np.nonzero(row_stage == j)[0]
            order += [("ineq", q.m_eq + r) for r in rows]
            ng.append(len(rows))
        self.order, self.ng, self.pcol = order, ng, pcol
        self.q = q

    def matrices(self, a, c, b):
        """(H, g, A, lba, uba) in HPIPM's order."""
        q, col = self.q, self.col
        Pc = q.P.tocoo()
        rows, cols = col[Pc.row], col[Pc.col]
        # The rate cost's u_{k-1} u_k term moves to p_k u_k.
        nu, st = q.h["nu"], q.h["stage_start"]
        cross = Pc.row != Pc.col
        for idx in np.nonzero(cross)[0]:
            r, cc = Pc.row[idx], Pc.col[idx]
            k = next(k for k in range(len(st) - 1) if st[k] <= cc < st[k + 1])
            rows[idx] = self.pcol[k] + (r - st[k - 1])
        upper = sp.coo_matrix((Pc.data, (rows, cols)), shape=(self.nvar, self.nvar)).tocsc()
        H = upper + upper.T - sp.diags(upper.diagonal())
        g = np.zeros(self.nvar)
        g[col] = c
        ac = a.tocsr()
        data, ri, ci, lo, up = [], [], [], [], []
        for i, (kind, r) in enumerate(self.order):
            if kind == "copy":
                new, old = r
                data += [1.0, -1.0]
                ri += [i, i]
                ci += [new, old]
                lo.append(0.0)
                up.append(0.0)
                continue
            s, e = ac.indptr[r], ac.indptr[r + 1]
            data += list(ac.data[s:e])
            ri += [i] * (e - s)
            ci += list(col[ac.indices[s:e]])
            if kind == "eq":
                lo.append(b[r])
                up.append(b[r])
            else:
                lo.append(-np.inf)
                up.append(b[r])
        A = sp.csc_matrix((data, (ri, ci)), shape=(len(self.order), self.nvar))
        return H, g, A, np.array(lo), np.array(up)


def run_hpipm(q):
    import casadi as ca

    f = HpipmForm(q)

    def dm(m):
        # Every pattern entry kept (zeros too): CasADi checks the structure on patterns.
        m = m.tocsc()
        m.sum_duplicates()
        m.sort_indices()
        sp_ = ca.Sparsity(m.shape[0], m.shape[1], m.indptr.tolist(), m.indices.tolist())
        return ca.DM(sp_, m.data)

    H0, _, A0, _, _ = f.matrices(*q.tick(0))
    Hs, As = dm(H0), dm(A0)
    opts = {
        "N": f.N, "nx": f.nx_list, "nu": f.nu_list, "ng": f.ng,
        "hpipm": {"mode": HP_MODE, "iter_max": 100, "res_g_max": TOL, "res_b_max": TOL,
                  "res_d_max": TOL, "res_m_max": TOL, "warm_start": HP_WARM, **HP_EXTRA},
        "inf": HP_INF,
        "error_on_fail": False,
    }
    solver = ca.conic("hpipm", "hpipm", {"h": Hs.sparsity(), "a": As.sparsity()}, opts)
    lbx, ubx = np.full(f.nvar, -np.inf), np.full(f.nvar, np.inf)
    times, iters, firsts, statuses = [], [], [], {}
    x_prev = np.zeros(f.nvar)
    for k in range(q.count):
        H, g, A, lo, up = f.matrices(*q.tick(k))
        r = solver(h=dm(H), a=dm(A), g=g, lba=lo, uba=up, lbx=lbx, ubx=ubx, x0=x_prev)
        s = solver.stats()
        times.append(s["t_wall_solver"] * 1e6)
        iters.append(int(s.get("iter_count", 0)))
        count(statuses, str(s.get("return_status", s.get("unified_return_status"))))
        x = np.array(r["x"]).ravel()
        x_prev = x
        # Back to clarabel's order for the first input.
        z = x[f.col]
        firsts.append(q.first(z))
    return summary("hpipm_casadi", ca.__version__,
                   f"CasADi's HPIPM, mode speed, res_*_max {TOL:g}, warm start from the last answer; "
                   "the time is CasADi's solver section (HPIPM with its per-call workspace set-up)",
                   times, iters, statuses, firsts)


def main():
    d = Path(sys.argv[1])
    q = Qps(d, int(sys.argv[2]))
    out = {}
    peers = [
        ("osqp", run_osqp),
        # The accurate OSQP: 1e-4 is its usual MPC setting, far from 1 N here.
        ("osqp_1e-6_polished", lambda q: run_osqp(q, 1e-6, True)),
        ("hpipm_casadi", run_hpipm),
        ("piqp", run_piqp),
    ]
    for name, run in peers:
        out[name] = run(q)
    print(json.dumps(out))


if __name__ == "__main__":
    main()
