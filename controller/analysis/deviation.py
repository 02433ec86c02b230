"""Distance from the tool to the scenario's geometric path, not to the target of the moment.

The path is the trajectory's poses at the samples s (nominal time): a polyline in position,
and a chain of chords between unit quaternions in orientation. The distance of a point to the
polyline is exact, found in one of two ways:

- Paths of up to TREE_ABOVE pieces (100 s at 500 Hz), with numpy alone (scipy.spatial would
  load LAPACK, which a dls run does without): the pieces are grouped in runs of K
  consecutive ones (K about the square root of their number), each run bounded by a sphere
  that holds its vertices, and so the whole run. The distance to the run whose sphere is
  nearest bounds the distance to the path from above; a run whose sphere is farther cannot
  hold the nearest point and is skipped; the others are measured piece by piece: about 2K
  pieces per point.
- Longer paths, with a k-d tree (scipy.spatial.cKDTree) over the pieces' midpoints: with d
  the distance to the nearest midpoint and h the largest half-length of a piece, the nearest
  point lies on a piece whose midpoint is within d + h, and only those are measured. Long
  pieces are first cut into collinear ones (the polyline stays as it is), so that h stays
  near the typical piece: long runs stay near-linear in their length.

Orientation is done the same way on the quaternions (q and -q the same rotation): the tool's
orientation against the nearest orientation anywhere on the path. Only one of q and -q is
measured where the other is certified to be no nearer (`_side`: all of the path on one side of
the plane q.x = 0), which is every step of a path that turns by less than a half turn.
"""

from __future__ import annotations

import itertools

import numpy as np
from numpy.typing import NDArray

from ..rotations import Array

TREE_ABOVE = 50_000  # pieces: longer paths are measured with the k-d tree
_ROWS = 256  # points per block of the runs' pass: (rows, runs, k) temporaries of a few MB
_MAX_PAIRS = 1 << 21  # (point, piece) pairs the tree's pass measures at once: ~100 MB


class Polyline:
    """The polyline through path (M, k), measured from points (N, k) by `distance`."""

    def __init__(self, path: Array) -> None:
        path = np.asarray(path, float)
        keep = np.concatenate([[True], np.any(path[1:] != path[:-1], axis=1)])
        path = path[keep]  # a repeated vertex (a hold) adds nothing to the polyline
        if len(path) == 1:
            path = np.concatenate([path, path])  # one piece of length 0: the distance to the point
        self.distance = (_Tree(path) if len(path) - 1 > TREE_ABOVE else _Runs(path)).distance


class _Runs:
    """Runs of K consecutive pieces, each in a bounding sphere (the module's first way)."""

    def __init__(self, path: Array) -> None:
        pieces = len(path) - 1
        k = max(8, int(np.ceil(np.sqrt(pieces))))
        runs = -(-pieces // k)
        # every run has K pieces: the last one's missing ones repeat the path's end point
        v = path[np.minimum(np.arange(runs * k + 1), pieces)]
        self.a = v[:-1].reshape(runs, k, -1)
        self.ab = (v[1:] - v[:-1]).reshape(runs, k, -1)
        self.den = np.maximum(np.einsum("rki,rki->rk", self.ab, self.ab), 1e-300)
        ends = np.concatenate([self.a, v[k::k][:, None, :]], axis=1)  # each run's K + 1 vertices
        self.centre = 0.5 * (ends.min(axis=1) + ends.max(axis=1))
        off = ends - self.centre[:, None]
        self.radius = np.sqrt(np.einsum("rki,rki->rk", off, off).max(axis=1))

    def _to_runs(self, x: Array, runs: NDArray[np.intp]) -> Array:
        """Distance (n,) from points x (n, k) to the runs `runs` (n,), piece by piece."""
        a, ab = self.a[runs], self.ab[runs]
        xa = x[:, None, :] - a
        u = np.clip(np.einsum("nki,nki->nk", xa, ab) / self.den[runs], 0.0, 1.0)
        gap = xa - u[..., None] * ab
        return np.sqrt(np.einsum("nki,nki->nk", gap, gap).min(axis=1))

    def distance(self, points: Array) -> Array:
        """Distance (N,) from each of points (N, k) to the polyline."""
        x_all = np.asarray(points, float)
        out = np.empty(len(x_all))
        for r0 in range(0, len(x_all), _ROWS):
            x = x_all[r0:r0 + _ROWS]
            dc = x[:, None, :] - self.centre[None]
            lower = np.sqrt(np.einsum("nri,nri->nr", dc, dc)) - self.radius
            first = lower.argmin(axis=1)
            best = self._to_runs(x, first)  # an upper bound, and most often the answer
            lower[np.arange(len(x)), first] = np.inf
            rows, runs = np.nonzero(lower < best[:, None])
            if len(rows):
                np.minimum.at(best, rows, self._to_runs(x[rows], runs))
            out[r0:r0 + _ROWS] = best
        return out


class _Tree:
    """A k-d tree over the pieces' midpoints (the module's second way)."""

    def __init__(self, path: Array) -> None:
        from scipy.spatial import cKDTree  # only here: scipy loads LAPACK

        length = np.linalg.norm(path[1:] - path[:-1], axis=1)
        pieces = np.ceil(length / (4.0 * float(np.median(length)))).astype(np.intp)
        if pieces.sum() > 2 * len(length):  # a few very long pieces: cut at the mean instead
            pieces = np.ceil(length / (length.sum() / len(length))).astype(np.intp)
        if pieces.max() > 1:
            start = np.repeat(path[:-1], pieces, axis=0)
            step = np.repeat((path[1:] - path[:-1]) / pieces[:, None], pieces, axis=0)
            k = np.arange(pieces.sum()) - np.repeat(np.cumsum(pieces) - pieces, pieces)
            path = np.concatenate([start + k[:, None] * step, path[-1:]])
        self.a, self.ab = path[:-1], path[1:] - path[:-1]
        self.den = np.maximum(np.einsum("ci,ci->c", self.ab, self.ab), 1e-300)
        self.half = 0.5 * float(np.sqrt(self.den.max()))
        self.tree = cKDTree(self.a + 0.5 * self.ab)

    def distance(self, points: Array) -> Array:
        """Distance (N,) from each of points (N, k) to the polyline."""
        x = np.asarray(points, float)
        n = len(x)
        if not n:
            return np.zeros(0)
        d_mid, _ = self.tree.query(x)
        # every piece with a point nearer than the nearest midpoint has its midpoint within
        # d_mid + half (the 1e-12 covers the tree's rounding)
        near = self.tree.query_ball_point(x, d_mid + self.half + 1e-12 * (1.0 + d_mid), return_sorted=False)
        counts = np.fromiter(map(len, near), np.intp, n)
        ends = np.cumsum(counts)
        out = np.empty(n)
        lo = 0
        while lo < n:  # blocks of points with at most _MAX_PAIRS pieces in all (at least one point)
            start = int(ends[lo] - counts[lo])
            hi = max(int(np.searchsorted(ends, start + _MAX_PAIRS, side="right")), lo + 1)
            j = np.fromiter(itertools.chain.from_iterable(near[lo:hi]), np.intp, int(ends[hi - 1]) - start)
            c = counts[lo:hi]
            xa = np.repeat(x[lo:hi], c, axis=0) - self.a[j]
            u = np.clip(np.einsum("ni,ni->n", xa, self.ab[j]) / self.den[j], 0.0, 1.0)
            gap = xa - u[:, None] * self.ab[j]
            out[lo:hi] = np.minimum.reduceat(np.sqrt(np.einsum("ni,ni->n", gap, gap)), np.cumsum(c) - c)
            lo = hi
        return out


def position_deviation(p: Array, path_p: Array) -> Array:
    """Distance [m] (N,) from tool positions p (N, 3) to the polyline path_p (M, 3)."""
    return Polyline(path_p).distance(p)


def rotation_deviation(quat: Array, path_quat: Array) -> Array:
    """Angle [rad] (N,) from tool orientations quat (N, 4) [w x y z] to the nearest orientation
    on the path path_quat (M, 4): the chordal distance c to the chain of arcs between the
    path's (sign-continuous) quaternions, as the rotation angle 4 asin(c / 2)."""
    path = np.asarray(path_quat, float).copy()
    flip = np.einsum("ni,ni->n", path[1:], path[:-1]) < 0.0  # one hemisphere along the chain
    signs = np.cumprod(np.concatenate([[1.0], np.where(flip, -1.0, 1.0)]))
    path *= signs[:, None]
    q = np.asarray(quat, float)
    chain = Polyline(path)
    side = _side(q, path)
    both = chain.distance(np.where(side[:, None] < 0.0, -q, q))
    open_ = side == 0.0  # not certified: both signs measured
    if open_.any():
        both[open_] = np.minimum(both[open_], chain.distance(-q[open_]))
    # a chord c between unit quaternions spans the arc 2 asin(c/2), a rotation of twice that;
    # the nearest point on a chord lies inside the sphere, which only shortens c (by at most
    # the arc's sagitta, 1e-7 for pieces of 1 mrad).
    return 4.0 * np.arcsin(np.clip(both / 2.0, 0.0, 1.0))


def _side(q: Array, path: Array, margin: float = 1e-9) -> Array:
    """(N,) +1 where the chain through path (M, 4) is nowhere nearer to -q than to q (rows of
    q (N, 4)), -1 where nowhere nearer to q than to -q, 0 where that is not certified.

    Every point p of the chain is a convex combination of its vertices, and |q + p|^2 =
    |q - p|^2 + 4 q.p: where q.v >= 0 at every vertex v, -q is nowhere nearer than q. The
    vertices are taken in runs of K consecutive ones, each in a ball (centre c, radius r), and
    q.v >= q.c - |q| r on it: the sign is certified with (N, M / K) products, not (N, M). The
    margin keeps a rounding error of q.c off the certificate."""
    path = path[np.concatenate([[True], np.any(path[1:] != path[:-1], axis=1)])]  # holds add no vertex
    m = len(path)
    k = max(8, int(np.ceil(np.sqrt(m))))
    runs = -(-m // k)
    v = path[np.minimum(np.arange(runs * k), m - 1)].reshape(runs, k, -1)
    centre = 0.5 * (v.min(axis=1) + v.max(axis=1))
    radius = np.sqrt(((v - centre[:, None]) ** 2).sum(axis=2).max(axis=1))
    qc = np.einsum("ni,ri->nr", q, centre)  # not @: a BLAS product would start OpenBLAS's threads
    slack = np.linalg.norm(q, axis=1, keepdims=True) * radius + margin
    return np.where((qc - slack).min(axis=1, initial=np.inf) >= 0.0, 1.0,
                    np.where((qc + slack).max(axis=1, initial=-np.inf) <= 0.0, -1.0, 0.0))
