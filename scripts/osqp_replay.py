"""Replays the QPs exported by `tether-team bench mpc` through OSQP.

OSQP is set up once and updated in place (warm started), eps 1e-4, and reports
its own solve time. Prints JSON on stdout.
"""
import json
import sys
from pathlib import Path

import numpy as np
import osqp
import scipy.sparse as sp

d = Path(sys.argv[1])
count = int(sys.argv[2])
h = json.loads((d / "header.json").read_text())
n, m, m_eq, a_nnz = h["n"], h["m"], h["m_eq"], h["a_nnz"]
off, ln = h["first_input"]
P = sp.csc_matrix((np.array(h["P"]["data"]), np.array(h["P"]["indices"]), np.array(h["P"]["indptr"])), shape=(n, n))
rows = a_nnz + n + m
vals = np.fromfile(d / "qps.f64", dtype="<f8").reshape(count, rows)
A_indices = np.array(h["A"]["indices"])
A_indptr = np.array(h["A"]["indptr"])
# OSQP drops explicit zeros at set-up; keep the pattern with a value far below its tolerance.
TINY = 1e-30


def a_of(v):
    ax = v[:a_nnz].copy()
    ax[ax == 0.0] = TINY
    return ax


def bounds(b):
    lo = np.full(m, -np.inf)
    lo[:m_eq] = b[:m_eq]
    return lo, b.copy()


v0 = vals[0]
A0 = sp.csc_matrix((a_of(v0), A_indices, A_indptr), shape=(m, n))
l0, u0 = bounds(v0[a_nnz + n:])
prob = osqp.OSQP()
prob.setup(P, v0[a_nnz:a_nnz + n], A0, l0, u0, eps_abs=1e-4, eps_rel=1e-4, warm_starting=True,
           polishing=False, verbose=False, max_iter=4000)
times, iters, firsts, statuses = [], [], [], {}
for k in range(count):
    v = vals[k]
    lo, up = bounds(v[a_nnz + n:])
    if k > 0:
        prob.update(Ax=a_of(v), q=v[a_nnz:a_nnz + n], l=lo, u=up)
    r = prob.solve()
    times.append(r.info.solve_time * 1e6)
    iters.append(int(r.info.iter))
    st = str(r.info.status)
    statuses[st] = statuses.get(st, 0) + 1
    x = r.x if r.x is not None else np.full(n, np.nan)
    firsts.append([float(t) for t in x[off:off + ln]])
t = np.sort(np.array(times))
out = {
    "version": osqp.__version__,
    "median_us": float(np.median(t)),
    "p99_us": float(t[int(round((len(t) - 1) * 0.99))]),
    "max_us": float(t[-1]),
    "iterations_median": int(np.median(iters)),
    "iterations_max": int(max(iters)),
    "statuses": statuses,
    "settings": "eps_abs = eps_rel = 1e-4, warm start, no polish, max_iter 4000, updated in place",
    "first_inputs": firsts,
}
print(json.dumps(out))
