"""Batched box-constrained quadratic programs by a primal active-set method, as used in box-DDP.

Minimise ``1/2 v' H v + g' v`` subject to ``lo <= v <= hi`` (H positive definite) for every element of a batch
at once.  The method (Nocedal and Wright, Numerical Optimization, ch. 16.5) keeps a feasible point and a working
set of variables held at a bound.  Each iteration solves the problem with the working set held; if that point is
infeasible it steps to the first bound met and adds that variable; if it is feasible and some held variable's
multiplier has the wrong sign it releases the worst one; otherwise it stops, at the exact minimiser.  Unlike
projected-gradient or projected-Newton schemes it is not slowed down by the very ill-conditioned Hessians of the
tracking problem (condition numbers of 1e7 occur), and for four variables it ends within a handful of iterations.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fesgait.model.params import BoolArray, FloatArray


@dataclass(frozen=True)
class BoxQPResult:
    """Solution ``v`` ``(n_batch, n)``, the free (not held at a bound) variables there, and whether it converged."""

    v: FloatArray
    free: BoolArray
    converged: BoolArray


def solve_box_qp(h: FloatArray, g: FloatArray, lo: FloatArray, hi: FloatArray, v0: FloatArray,
                 max_iterations: int | None = None) -> BoxQPResult:
    """Solve a batch of box-constrained QPs exactly.

    Parameters
    ----------
    h
        ``(n_batch, n, n)`` symmetric positive definite Hessians.
    g
        ``(n_batch, n)`` gradients at 0.
    lo, hi
        ``(n_batch, n)`` bounds, ``lo <= hi``.
    v0
        ``(n_batch, n)`` feasible starting point (projected onto the box first).
    max_iterations
        Iteration cap (default ``4 n + 4``, more than the method needs).
    """
    n_batch, n = np.shape(g)
    v = np.clip(v0, lo, hi)
    at_lo = np.zeros((n_batch, n), bool)
    at_hi = np.zeros((n_batch, n), bool)
    done = np.zeros(n_batch, bool)
    eye = np.eye(n)
    rows = np.arange(n_batch)
    scale = np.maximum(np.abs(g).max(axis=1), np.einsum("bii->b", h) * np.maximum(np.abs(hi - lo).max(axis=1), 1.0))
    tol = 1e-12 * scale
    for _ in range(max_iterations or 4 * n + 4):
        held = at_lo | at_hi
        free = ~held
        grad = np.einsum("bij,bj->bi", h, v) + g
        both = free[:, :, None] & free[:, None, :]
        h_free = np.where(both, h, eye * held[:, :, None])
        p = np.linalg.solve(h_free, np.where(free, -grad, 0.0)[..., None])[..., 0]
        stationary = np.max(np.abs(p) * np.einsum("bii->bi", h), axis=1) <= tol
        # Step towards the working-set minimiser, stopping at the first bound met.
        with np.errstate(divide="ignore", invalid="ignore"):
            to_bound = np.where(p < 0, (lo - v) / p, np.where(p > 0, (hi - v) / p, np.inf))
        to_bound = np.where(free, np.maximum(to_bound, 0.0), np.inf)
        blocking = np.argmin(to_bound, axis=1)
        alpha = np.minimum(1.0, to_bound[rows, blocking])
        stepping = ~done & ~stationary
        v = np.where(stepping[:, None], v + alpha[:, None] * p, v)
        hit = stepping & (alpha < 1.0)
        hit_lo = hit & (p[rows, blocking] < 0)
        hit_hi = hit & (p[rows, blocking] > 0)
        at_lo[rows[hit_lo], blocking[hit_lo]] = True
        at_hi[rows[hit_hi], blocking[hit_hi]] = True
        v = np.where(at_lo, lo, np.where(at_hi, hi, v))
        # At a working-set minimiser: release the held variable whose multiplier has the wrong sign, if any.
        checking = ~done & stationary
        mult = np.where(at_lo, grad, np.where(at_hi, -grad, np.inf))
        worst = np.argmin(mult, axis=1)
        release = checking & (mult[rows, worst] < -tol)
        at_lo[rows[release], worst[release]] = False
        at_hi[rows[release], worst[release]] = False
        done |= checking & ~release
        if done.all():
            break
    return BoxQPResult(v=v, free=~(at_lo | at_hi), converged=done)
