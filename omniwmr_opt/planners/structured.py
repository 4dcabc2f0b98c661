"""Exact first and second derivatives of a collocation NLP, assembled from per-point blocks (CasADi).

The collocation NLP has two kinds of constraints: rows affine in the decision vector x (the collocation
defects, the peak epigraph rows) and rows that are one small function evaluated at every collocation
point, on that point's variables plus a few shared ones (the mount, the peak variables). Its
Jacobian and Hessian are therefore block-sparse, one small block per point. We differentiate one
point's SX function (tens of variables) and scatter the mapped blocks into the NLP's sparse matrices
with one constant 0/1 matrix. CasADi's own route, expanding the whole NLP to SX and differentiating
that, builds far larger functions far more slowly (why: docs/decisions/0001-structured-nlp-derivatives.md).

IPOPT sees the result through nlpsol's ``grad_f``, ``jac_g`` and ``hess_lag`` options, with the
signatures nlpsol would have generated itself.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np


@dataclass(frozen=True)
class PointBlock:
    """One SX function ``fn(y, c, p)`` evaluated at n_k collocation points.

    ``index[i, k]`` is the position in x of local variable i at point k; the local order must follow
    the global one (so the local upper triangle is the global one). ``c`` at point k is the column k of
    ``constants`` (n_c, n_k), followed by the NLP parameters ``p[parameter_index[:, k]]`` (per-point
    parameters: what a start chooses at each point); ``fn``'s own p is the leading part of the NLP's
    parameters (shared by every point). ``rows[r, k]`` is the g row that output row r (outputs stacked in
    order) takes at point k; set by :func:`place`.
    """

    fn: ca.Function
    index: np.ndarray
    constants: np.ndarray
    parameter_index: np.ndarray | None = None

    @property
    def n_points(self) -> int:
        return self.index.shape[1]

    def point_data(self, p: ca.MX):
        """c at every point (n_c, n_k): the constants, then the per-point parameters."""
        if self.parameter_index is None:
            return ca.DM(self.constants)
        pp = ca.reshape(p[self.parameter_index.ravel(order="F").tolist()], *self.parameter_index.shape)
        return ca.vertcat(ca.DM(self.constants), pp)

    def shared_parameters(self, p: ca.MX) -> ca.MX:
        """The leading NLP parameters ``fn`` takes as its p."""
        return p[:self.fn.size1_in(2)]

    def outputs(self, x: ca.MX, p: ca.MX) -> list[ca.MX]:
        """The block's outputs at every point, each (rows, n_k), as MX in x and p."""
        return self.fn.map(self.n_points).call([_local(x, self), self.point_data(p), self.shared_parameters(p)])


@dataclass(frozen=True)
class PlacedBlock:
    block: PointBlock
    rows: np.ndarray  # (sum of output sizes, n_k): g row of each output row at each point


def nlp_derivatives(x: ca.MX, p: ca.MX, f: ca.MX, g: ca.MX, affine_rows: np.ndarray,
                    blocks: list[PlacedBlock]) -> dict[str, ca.Function]:
    """nlpsol's ``nlp`` oracle and its ``grad_f``, ``jac_g``, ``hess_lag`` for f(x, p) quadratic in x (its
    Hessian constant in x; it may depend on p), the g rows ``affine_rows`` affine in x (constant Jacobian, independent of p) and
    every other row produced by exactly one point of one block."""
    n_x, n_g = x.shape[0], g.shape[0]
    zeros_x, zeros_p = np.zeros(n_x), np.zeros(p.shape[0])
    lam_f, lam_g = ca.MX.sym("lam_f"), ca.MX.sym("lam_g", n_g)

    # Jacobian: the affine rows' constant entries, then every block's mapped per-point Jacobians
    j_aff = ca.Function("jac_affine", [x, p], [ca.jacobian(g[affine_rows.tolist()], x)])(zeros_x, zeros_p)
    r_aff, c_aff = j_aff.sparsity().get_triplet()
    jac_rows, jac_cols = [affine_rows[np.asarray(r_aff, int)]], [np.asarray(c_aff, int)]
    jac_blocks, hess_rows, hess_cols, hess_blocks = [], [], [], []
    for pb in blocks:
        fn = pb.block.fn
        y, c, pp = (ca.SX.sym(fn.name_in(i), fn.sparsity_in(i)) for i in range(3))
        out = ca.vertcat(*fn.call([y, c, pp]))
        jac = ca.jacobian(out, y)
        jr, jc = (np.asarray(v, int) for v in jac.sparsity().get_triplet())
        lam = ca.SX.sym("lam", out.shape[0])
        hess = ca.triu(ca.hessian(ca.dot(lam, out), y)[0])
        hr, hc = (np.asarray(v, int) for v in hess.sparsity().get_triplet())
        jac_fn = ca.Function(f"{fn.name()}_jac", [y, c, pp], [ca.vertcat(*jac.nonzeros())])
        hess_fn = ca.Function(f"{fn.name()}_hess", [y, c, pp, lam], [ca.vertcat(*hess.nonzeros())])
        idx, rows = pb.block.index, pb.rows
        if np.any(np.diff(idx, axis=0) <= 0):
            raise ValueError(f"{fn.name()}: local variables must be in increasing global order")
        jac_rows.append(rows[jr].ravel(order="F"))
        jac_cols.append(idx[jc].ravel(order="F"))
        hess_rows.append(idx[hr].ravel(order="F"))
        hess_cols.append(idx[hc].ravel(order="F"))
        jac_blocks.append((pb, jac_fn))
        hess_blocks.append((pb, hess_fn))

    jac_sp, jac_order = _scatter(n_g, n_x, np.concatenate(jac_rows), np.concatenate(jac_cols), gather=False)
    n_aff = len(r_aff)
    values = [ca.DM(np.asarray(j_aff.nonzeros()))] if n_aff else []
    for pb, jac_fn in jac_blocks:
        y = _local(x, pb.block)
        values.append(ca.vec(jac_fn.map(pb.block.n_points)(y, pb.block.point_data(p), pb.block.shared_parameters(p))))
    # every Jacobian entry comes from exactly one source: a permutation, not a sum
    jac_g = ca.MX(jac_sp, ca.vertcat(*values)[jac_order.tolist()])

    # Hessian of the Lagrangian (upper triangle): lam_f times the objective's constant Hessian, plus
    # every point's Hessian of its multiplier-weighted rows
    hess_f = ca.Function("hess_f", [x, p], [ca.triu(ca.hessian(f, x)[0])])
    fr, fc = (np.asarray(v, int) for v in hess_f.sparsity_out(0).get_triplet())
    hess_sp, hess_gather = _scatter(n_x, n_x, np.concatenate([fr] + hess_rows), np.concatenate([fc] + hess_cols))
    values = [lam_f * hess_f(zeros_x, p).nz[:]]
    for pb, hess_fn in hess_blocks:
        y = _local(x, pb.block)
        lam = ca.reshape(lam_g[pb.rows.ravel(order="F").tolist()], pb.rows.shape[0], pb.block.n_points)
        values.append(ca.vec(hess_fn.map(pb.block.n_points)(y, pb.block.point_data(p), pb.block.shared_parameters(p),
                                                            lam)))
    hess = ca.MX(hess_sp, ca.mtimes(hess_gather, ca.vertcat(*values)))

    return {
        "nlp": ca.Function("nlp", [x, p], [f, g], ["x", "p"], ["f", "g"]),
        "grad_f": ca.Function("nlp_grad_f", [x, p], [f, ca.gradient(f, x)], ["x", "p"], ["f", "grad_f_x"]),
        "jac_g": ca.Function("nlp_jac_g", [x, p], [g, jac_g], ["x", "p"], ["g", "jac_g_x"]),
        "hess_lag": ca.Function("nlp_hess_l", [x, p, lam_f, lam_g], [hess],
                                ["x", "p", "lam_f", "lam_g"], ["triu_hess_gamma_x_x"]),
    }


def _local(x: ca.MX, block: PointBlock) -> ca.MX:
    return ca.reshape(x[block.index.ravel(order="F").tolist()], block.index.shape[0], block.n_points)


def _scatter(n_rows: int, n_cols: int, rows: np.ndarray, cols: np.ndarray, gather: bool = True):
    """The sparsity holding the entries (rows, cols), and the 0/1 matrix that sums each entry's value
    (in the given order) into its nonzero of that sparsity (column-major, as CasADi stores them); with
    ``gather=False``, for entries that never repeat, the entry each nonzero takes instead."""
    order = np.lexsort((rows, cols))
    key = cols[order].astype(np.int64) * n_rows + rows[order]
    first = np.r_[True, key[1:] != key[:-1]]
    nz_of_sorted = np.cumsum(first) - 1
    nz = np.empty(len(rows), int)
    nz[order] = nz_of_sorted
    u_rows, u_cols = rows[order][first], cols[order][first]
    colind = np.searchsorted(u_cols, np.arange(n_cols + 1), side="left")
    sp = ca.Sparsity(n_rows, n_cols, colind.tolist(), u_rows.tolist())
    if not gather:
        if not first.all():
            raise ValueError("repeated entries need the summing matrix")
        return sp, order
    gather = ca.DM.triplet(nz.tolist(), list(range(len(rows))), ca.DM.ones(len(rows)), int(first.sum()), len(rows))
    return sp, gather
