"""IPOPT's iterations condensed to a progress bar (a terminal) or a line every few iterations (a log)."""

from __future__ import annotations

import sys
import time

import casadi as ca
import numpy as np
from tqdm import tqdm

LOG_EVERY = 25


class IterationProgress(ca.Callback):
    """IPOPT iterations condensed to a progress bar: iteration, objective, infeasibility, time."""

    def __init__(self, name, nlp_sizes, lbg, ubg, max_iter):
        ca.Callback.__init__(self)
        self.nx, self.ng = nlp_sizes
        self.lbg, self.ubg = lbg, ubg
        self.max_iter = max_iter
        self.bar = None
        self.enabled = False
        self.start = time.perf_counter()
        self.construct(name, {})

    def get_n_in(self):
        return ca.nlpsol_n_out()

    def get_n_out(self):
        return 1

    def get_name_in(self, i):
        return ca.nlpsol_out(i)

    def get_name_out(self, i):
        return "ret"

    def get_sparsity_in(self, i):
        n = ca.nlpsol_out(i)
        if n == "f":
            return ca.Sparsity.scalar()
        if n in ("x", "lam_x"):
            return ca.Sparsity.dense(self.nx)
        if n in ("g", "lam_g"):
            return ca.Sparsity.dense(self.ng)
        return ca.Sparsity(0, 0)

    def reset(self, enabled: bool, label: str):
        self.enabled, self.label, self.iteration = enabled, label, 0
        self.start = time.perf_counter()
        if self.bar is not None:
            self.bar.close()
        # a live bar on a terminal; a condensed line every LOG_EVERY iterations in a log
        self.bar = tqdm(total=self.max_iter, desc=label, unit="it", leave=False) if enabled and sys.stderr.isatty() else None

    def eval(self, arg):
        if not self.enabled:
            return [0]
        self.iteration += 1
        names = ca.nlpsol_out()
        g = np.asarray(arg[names.index("g")]).ravel()
        inf = max(0.0, float(np.max(np.maximum(self.lbg - g, g - self.ubg), initial=0.0)))
        obj, elapsed = float(arg[names.index("f")]), time.perf_counter() - self.start
        if self.bar is not None:
            self.bar.update(1)
            self.bar.set_postfix(obj=f"{obj:.5g}", inf=f"{inf:.1e}", t=f"{elapsed:.1f}s")
        elif self.iteration % LOG_EVERY == 1:
            print(f"{self.label}: iteration {self.iteration - 1:4d}  objective {obj:.6g}  infeasibility {inf:.1e}  "
                  f"time {elapsed:.1f} s", file=sys.stderr, flush=True)
        return [0]

    def close(self):
        if self.bar is not None:
            self.bar.close()
            self.bar = None
