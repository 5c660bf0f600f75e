"""The split's exported problems (team-mpc/src/backend/export.rs) solved by
clarabel at 1e-12 (at 1e-10 its first inputs can be 1e-4 off), read
independently of the HPIPM harness: the harness's check. usage: ocp_reference.py DIR TICKS [EVERY]; prints JSON
{"first_inputs": [[...] per checked tick], "ticks": [...], "statuses": [...]}.
"""
import json
import sys
from pathlib import Path

import clarabel
import numpy as np
import scipy.sparse as sp


class Part:
    def __init__(self, shape_path, values_path):
        tok = shape_path.read_text().split()
        it = iter(tok)
        self.nx, self.nu, self.n = int(next(it)), int(next(it)), int(next(it))
        self.inputs = [int(next(it)) for _ in range(self.nu)]
        self.l1, self.l2 = float(next(it)), float(next(it))
        self.rows = []
        for _ in range(self.n + 1):
            stage = []
            for _ in range(int(next(it))):
                ln, soft = int(next(it)), int(next(it))
                stage.append((soft, [int(next(it)) for _ in range(ln)]))
            self.rows.append(stage)
        nx, nu = self.nx, self.nu
        self.stage_len = nx * nx + nx * nu + 3 * nx + nu * nu + nu + nu * nx
        self.per_tick = nx + self.n * self.stage_len + sum(len(r[1]) + 1 for s in self.rows for r in s)
        self.vals = np.fromfile(values_path, dtype="<f8").reshape(-1, self.per_tick)

    def tick(self, t):
        """(P, q, A, b, cones, u0 slice) of tick t."""
        v, nx, nu, n = self.vals[t], self.nx, self.nu, self.n
        x0 = v[:nx]
        # z = [u_0, x_1, u_1, x_2, ..., u_{N-1}, x_N, slacks]
        u_at = lambda k: k * (nu + nx)
        x_at = lambda k: (k - 1) * (nu + nx) + nu  # k >= 1
        soft = [(k, j) for k, s in enumerate(self.rows) for j, r in enumerate(s) if r[0]]
        nz = n * (nu + nx) + len(soft)
        P = sp.lil_matrix((nz, nz))
        q = np.zeros(nz)
        eq_rows, eq_b, in_rows, in_b = [], [], [], []
        o = nx
        for k in range(n):
            d = v[o:o + self.stage_len]
            o += self.stage_len
            a = d[:nx * nx].reshape(nx, nx, order="F")
            b = d[nx * nx:nx * nx + nx * nu].reshape(nx, nu, order="F")
            c = d[nx * nx + nx * nu:][:nx]
            qd = d[nx * nx + nx * nu + nx:][:nx]
            ql = d[nx * nx + nx * nu + 2 * nx:][:nx]
            r_mat = d[nx * nx + nx * nu + 3 * nx:][:nu * nu].reshape(nu, nu, order="F")
            r = d[nx * nx + nx * nu + 3 * nx + nu * nu:][:nu]
            s = d[nx * nx + nx * nu + 3 * nx + nu * nu + nu:][:nu * nx].reshape(nu, nx, order="F")
            iu, ix1 = u_at(k), x_at(k + 1)
            P[iu:iu + nu, iu:iu + nu] = r_mat
            q[iu:iu + nu] += r
            if k == 0:
                q[iu:iu + nu] += s @ x0
            else:
                ix = x_at(k)
                P[iu:iu + nu, ix:ix + nx] = s
                P[ix:ix + nx, iu:iu + nu] = s.T
            for i in range(nx):
                P[ix1 + i, ix1 + i] += qd[i]
            q[ix1:ix1 + nx] += ql
            # x_{k+1} - A x_k - B u_k = c_k
            for i in range(nx):
                row = {ix1 + i: 1.0}
                for j in range(nu):
                    if b[i, j]:
                        row[iu + j] = row.get(iu + j, 0.0) - b[i, j]
                rhs = c[i]
                if k == 0:
                    rhs += a[i] @ x0
                else:
                    for j in range(nx):
                        if a[i, j]:
                            row[x_at(k) + j] = row.get(x_at(k) + j, 0.0) - a[i, j]
                eq_rows.append(row)
                eq_b.append(rhs)
        si = n * (nu + nx)
        for k, stage in enumerate(self.rows):
            for soft_row, idx in stage:
                coef = v[o:o + len(idx)]
                h = v[o + len(idx)]
                o += len(idx) + 1
                row = {}
                for j, cf in zip(idx, coef):
                    col = x_at(k) + j if j < nx else u_at(k) + j - nx
                    row[col] = row.get(col, 0.0) + cf
                if soft_row:
                    row[si] = -1.0
                    P[si, si] = self.l2
                    q[si] = self.l1
                    in_rows.append({si: -1.0})
                    in_b.append(0.0)
                    si += 1
                in_rows.append(row)
                in_b.append(h)
        rows = eq_rows + in_rows
        A = sp.lil_matrix((len(rows), nz))
        for i, row in enumerate(rows):
            for j, val in row.items():
                A[i, j] = val
        cones = [clarabel.ZeroConeT(len(eq_rows)), clarabel.NonnegativeConeT(len(in_rows))]
        return sp.triu(P.tocsc()).tocsc(), q, A.tocsc(), np.array(eq_b + in_b), cones


def main():
    d, ticks = Path(sys.argv[1]), int(sys.argv[2])
    every = int(sys.argv[3]) if len(sys.argv) > 3 else 1
    parts = []
    while (d / f"ocp{len(parts)}.txt").exists():
        p = len(parts)
        parts.append(Part(d / f"ocp{p}.txt", d / f"ocp{p}.f64"))
    n_in = max(i for p in parts for i in p.inputs) + 1
    out = {"ticks": [], "first_inputs": [], "statuses": []}
    settings = clarabel.DefaultSettings()
    settings.verbose = False
    settings.tol_gap_abs = settings.tol_gap_rel = settings.tol_feas = 1e-12
    settings.max_iter = 400
    for t in range(0, ticks, every):
        first, status = [float("nan")] * n_in, "Solved"
        for p in parts:
            P, q, A, b, cones = p.tick(t)
            sol = clarabel.DefaultSolver(P, q, A, b, cones, settings).solve()
            if str(sol.status) != "Solved":
                status = str(sol.status)
            for j, i in enumerate(p.inputs):
                first[i] = float(sol.x[j])
        out["ticks"].append(t)
        out["first_inputs"].append(first)
        out["statuses"].append(status)
    print(json.dumps(out))


if __name__ == "__main__":
    main()
