"""The paper's operators as kernel functions on arrays (docs/model.md §5, paper Appendix A).

Every kernel takes the genome description (a :class:`~peelshape.geometry.GenomeSpace`, or a
:class:`~peelshape.geometry.DesignSpace`, which is converted), plain arrays and an explicit
``numpy.random.Generator``; none touches global random state. The pymoo classes in
:mod:`peelshape.operators.pymoo_ops` only pass arguments through.

Genomes are flat, shape (..., k n) (curve after curve, see :mod:`peelshape.geometry`);
inside, the kernels work on the curve view (..., k, n).

Retry budgets (docs/model.md §5): each redraw loop is bounded by ``max_tries`` draws of a genome
(A.1) or of a pair (A.2) or of a mutation (A.3). Exhausting it falls back to the unfiltered curve
(A.1), a copy of the parents (A.2) or the original (A.3), followed by
:func:`~peelshape.geometry.move_curves_to_volume` where the volume is exceeded. The kernels
return the number of such fallbacks (and of redraws) so the caller can log them.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from peelshape.geometry import DesignSpace, GenomeSpace, move_curves_to_volume

__all__ = [
    "DEFAULT_FILTER_HALF_WIDTH",
    "DEFAULT_MAX_TRIES",
    "OperatorResult",
    "RepairResult",
    "as_genome_space",
    "lookahead_rise",
    "max_slope_for_room",
    "random_curves",
    "hat_filter_matrix",
    "sample_designs",
    "crossover_pairs",
    "mutate_designs",
    "repair_designs",
    "KERNELS",
]

#: Half-width of the A.1 hat filter as a fraction of the curve length (the paper leaves it
#: open; docs/model.md §5 A.1). 0.1 L is 5 nodes on the paper's 50-element mesh (weights 1,
#: .8, .6, .4, .2; 10 nodes on the 100-element mesh, so the smoothing is the same in S). Why
#: this value, measured on 2000 raw Table 11 curves:
#:
#: * the raw random walk has independent second differences of size ~c (mean |d| / c = 0.54):
#:   a zig-zag at the curvature bound; at 0.1 L the mean drops to 0.20;
#: * narrower kernels fail the curvature re-check at the ends, where the truncated,
#:   renormalised kernel bends steep ramps: 70 % of the curves fail at 0.04 L, 29 % at 0.06 L,
#:   none at 0.1 L (end ratios |d| / c <= 0.7);
#: * it keeps features of the paper's optimised shapes (a thin tip, a width peak near the start
#:   of the adhesive half: scales of L/5 and more); wider kernels only flatten the designs.
#:
#: The binding re-check is the volume (about 39 % of random designs have V <= V_max whatever
#: the width), so sampling costs ~2.6 draws per design.
DEFAULT_FILTER_HALF_WIDTH = 0.1

#: Redraw budget per genome (A.1), per pair (A.2) and per mutation (A.3).
DEFAULT_MAX_TRIES = 100


class OperatorResult(NamedTuple):
    """What a variation kernel returns.

    Attributes
    ----------
    X : ndarray
        The new genomes (shape documented by each kernel).
    n_fallbacks : int
        Genomes (A.1, A.3) or pairs (A.2) whose retry budget ran out.
    n_redraws : int
        Draws rejected by the constraint re-check (all of them, fallbacks included).
    """

    X: np.ndarray
    n_fallbacks: int
    n_redraws: int


class RepairResult(NamedTuple):
    """What :func:`repair_designs` returns.

    Attributes
    ----------
    X : ndarray, shape (m, k n)
        Repaired genomes.
    n_repaired : int
        Genomes that were changed at all.
    n_shrunk : int
        Genomes that needed the guaranteed last resorts (the curvature shrink after the
        relaxation sweeps ran out, or the volume move).
    """

    X: np.ndarray
    n_repaired: int
    n_shrunk: int


def as_genome_space(space):
    """The :class:`GenomeSpace` of ``space`` (a GenomeSpace or a DesignSpace)."""
    if isinstance(space, GenomeSpace):
        return space
    if isinstance(space, DesignSpace):
        return space.genome
    raise TypeError(f"expected a GenomeSpace or DesignSpace, got {type(space).__name__}")


def _check_tries(max_tries):
    if int(max_tries) != max_tries or max_tries < 1:
        raise ValueError(f"max_tries must be an integer >= 1, got {max_tries!r}")
    return int(max_tries)


def _ramp(n):
    """Interpolation weights ``(i - 1) / (n - 1)``, shape (n,); zeros for ``n = 1``."""
    return np.arange(n) / (n - 1) if n > 1 else np.zeros(1)


def _nodal(phi_a, phi_b, n):
    """``phi_i = phi_A + (phi_B - phi_A)(i - 1)/(n - 1)``: (..., k) pairs -> (..., k, n)."""
    return phi_a[..., None] + (phi_b - phi_a)[..., None] * _ramp(n)


# ---------------------------------------------------------------------------------------------
# A.1 random geometry
# ---------------------------------------------------------------------------------------------


def lookahead_rise(s, c):
    """``B(s)``: how far a curve still rises after slope ``s`` if it turns back at once.

    ``B(s) = q s - c q (q + 1) / 2`` with ``q = floor(s / c)`` for ``s > 0``, else 0
    (docs/model.md §5 A.1): the slope decreases by the largest allowed ``c`` per node until it is
    no longer positive.

    Parameters
    ----------
    s : array_like
        Slopes ``F_i - F_{i-1}`` (per node).
    c : array_like
        Largest change of slope per node ``F''_max L_opt²`` (``inf``: no bound, ``B = 0``).

    Returns
    -------
    ndarray, broadcast shape of ``s`` and ``c``
    """
    s, c = np.broadcast_arrays(np.asarray(s, dtype=float), np.asarray(c, dtype=float))
    finite = np.isfinite(c)
    c_safe = np.where(finite, c, 1.0)
    q = np.where((s > 0) & finite, np.floor(s / c_safe), 0.0)
    return q * s - c_safe * q * (q + 1.0) / 2.0


def max_slope_for_room(room, c):
    """Largest slope ``s >= 0`` with ``s + B(s) <= room``.

    ``h(s) = s + B(s)`` is continuous and increasing; on ``[q c, (q+1) c)`` it equals
    ``(q + 1)(s - c q / 2)`` and ``h(q c) = c q (q + 1) / 2``, so with the largest ``q`` having
    ``c q (q + 1) / 2 <= room`` the answer is ``s = room / (q + 1) + c q / 2``.

    Parameters
    ----------
    room : array_like
        Distance to the bound, ``F_max - F_{i-1}`` (negative values are treated as 0).
    c : array_like
        Largest change of slope per node (``inf``: the answer is ``room``).

    Returns
    -------
    ndarray, broadcast shape
    """
    room = np.maximum(np.asarray(room, dtype=float), 0.0)
    room, c = np.broadcast_arrays(room, np.asarray(c, dtype=float))
    finite = np.isfinite(c)
    c_safe = np.where(finite, c, 1.0)
    q = np.floor((np.sqrt(1.0 + 8.0 * room / c_safe) - 1.0) / 2.0)
    # the square root may be off by one ulp: fix q to the exact integer
    q = np.where(c_safe * q * (q + 1.0) / 2.0 > room, q - 1.0, q)
    q = np.where(c_safe * (q + 1.0) * (q + 2.0) / 2.0 <= room, q + 1.0, q)
    q = np.maximum(q, 0.0)
    return np.where(finite, room / (q + 1.0) + c_safe * q / 2.0, room)


def random_curves(space, n_samples, rng):
    """Raw A.1 curves: the sequential draw with the look-ahead bound (docs/model.md §5 A.1).

    ``F_1`` uniform in the box; for ``i = 2..n``, ``F_i = F_A + (F_B - F_A) phi_i`` with
    ``phi_i`` uniform in [0, 1] and ``[F_A, F_B]`` the values whose slope
    ``s = F_i - F_{i-1}`` keeps the curvature bound ``|s - s_prev| <= c`` (from ``i = 3``) and
    the look-ahead ``F_i + B(s) <= F_max``, ``F_i - B(-s) >= F_min`` (from ``i = 2``), clamped to
    the box (the look-ahead holds in exact arithmetic only).

    Parameters
    ----------
    space : GenomeSpace
    n_samples : int
    rng : numpy.random.Generator

    Returns
    -------
    ndarray, shape (n_samples, k, n)
        Curves that meet box and curvature (within the tolerance); volume unchecked.
    """
    k, n = space.n_curves, space.n_nodes
    lo, hi, c = space.curve_bounds  # each (k,)
    C = np.empty((n_samples, k, n))
    C[..., 0] = lo + (hi - lo) * rng.random((n_samples, k))
    s_prev = None
    for i in range(1, n):
        Fp = C[..., i - 1]
        s_hi = max_slope_for_room(hi - Fp, c)
        s_lo = -max_slope_for_room(Fp - lo, c)
        if s_prev is not None:
            s_hi = np.minimum(s_hi, s_prev + c)
            s_lo = np.maximum(s_lo, s_prev - c)
        FA = np.clip(Fp + s_lo, lo, hi)
        FB = np.clip(Fp + s_hi, lo, hi)
        FB = np.maximum(FA, FB)  # an interval emptied by round-off collapses to its end
        C[..., i] = FA + (FB - FA) * rng.random((n_samples, k))
        s_prev = C[..., i] - Fp
    return C


def hat_filter_matrix(n, half_width):
    """Row-stochastic hat (triangular) smoothing matrix, truncated and renormalised at the ends.

    Weight ``w_ij = max(0, 1 - |i - j| / h)`` with ``h`` the half-width in nodes; rows are
    divided by their sum, so near the ends the truncated kernel is renormalised. ``h <= 1``
    gives the identity.

    Parameters
    ----------
    n : int
        Nodes per curve.
    half_width : float
        ``h`` in nodes.

    Returns
    -------
    ndarray, shape (n, n)
    """
    i = np.arange(n)
    if half_width <= 1.0:
        return np.eye(n)
    w = np.maximum(0.0, 1.0 - np.abs(i[:, None] - i[None, :]) / float(half_width))
    return w / w.sum(axis=1, keepdims=True)


def sample_designs(
    space,
    n_samples,
    rng,
    *,
    filter_half_width=DEFAULT_FILTER_HALF_WIDTH,
    max_tries=DEFAULT_MAX_TRIES,
):
    """A.1: valid random geometries (docs/model.md §5 A.1).

    Draw raw curves (:func:`random_curves`), smooth each curve with the hat filter
    (:func:`hat_filter_matrix`, constant width), re-check box, curvature and volume and
    redraw the rejected genomes (all curves), at most ``max_tries`` draws per genome. A genome
    whose budget runs out keeps its last *unfiltered* draw (it meets box and curvature by
    construction), moved towards the minima if its volume is too large.

    Smoothing keeps the box (rows are convex combinations) and, away from the ends, the
    curvature bound (second differences are averaged); the truncated kernel at the ends can
    bend a steep ramp past the bound and the volume is not controlled at all, hence the
    re-check.

    Parameters
    ----------
    space : GenomeSpace or DesignSpace
    n_samples : int
    rng : numpy.random.Generator
    filter_half_width : float
        Hat half-width as a fraction of the curve length; see
        :data:`DEFAULT_FILTER_HALF_WIDTH`. 0 disables smoothing.
    max_tries : int
        Draws per genome before the fallback.

    Returns
    -------
    OperatorResult
        ``X`` shape (n_samples, k n).
    """
    g = as_genome_space(space)
    max_tries = _check_tries(max_tries)
    if filter_half_width < 0:
        raise ValueError(f"filter_half_width must be >= 0, got {filter_half_width!r}")
    M = hat_filter_matrix(g.n_nodes, filter_half_width * (g.n_nodes - 1))
    out = np.empty((n_samples, g.n_curves, g.n_nodes))
    last_raw = np.empty_like(out)
    pending = np.arange(n_samples)
    n_redraws = 0
    for _ in range(max_tries):
        if len(pending) == 0:
            break
        raw = random_curves(g, len(pending), rng)
        smooth = raw @ M.T
        ok = g.curves_feasible(smooth)
        out[pending[ok]] = smooth[ok]
        last_raw[pending[~ok]] = raw[~ok]
        n_redraws += int(np.count_nonzero(~ok))
        pending = pending[~ok]
    if len(pending):
        out[pending] = move_curves_to_volume(last_raw[pending], g)
    return OperatorResult(g.to_genome(out), int(len(pending)), n_redraws)


# ---------------------------------------------------------------------------------------------
# A.2 children
# ---------------------------------------------------------------------------------------------


def crossover_pairs(
    space,
    parents_a,
    parents_b,
    rng,
    *,
    mu_abs=0.05,
    mu_rel=0.25,
    max_tries=DEFAULT_MAX_TRIES,
):
    """A.2: two children per pair of parents (docs/model.md §5 A.2).

    Per curve: ``phi^abs_A, phi^abs_B`` uniform in ``[1 - mu_abs, 1 + mu_abs]``,
    ``phi^rel_A, phi^rel_B`` uniform in ``[-mu_rel, 1 + mu_rel]``, interpolated linearly over
    the nodes; child 1 ``phi^abs (phi^rel F^p + (1 - phi^rel) F^m)``, child 2 the same draws
    with ``p`` and ``m`` swapped. If either child fails box, curvature or volume the pair is
    redrawn (all draws), at most ``max_tries`` times; then the children are copies of the
    parents, moved towards the minima where the volume is exceeded.

    Parameters
    ----------
    space : GenomeSpace or DesignSpace
    parents_a, parents_b : array_like, shape (m, k n)
        Parents ``p`` and ``m`` of each pair.
    rng : numpy.random.Generator
    mu_abs, mu_rel : float
        Ranges of the absolute and relative factors (paper Table 11: 0.05, 0.25).
    max_tries : int
        Draws per pair before the fallback.

    Returns
    -------
    OperatorResult
        ``X`` shape (2, m, k n): ``X[0]`` child 1, ``X[1]`` child 2 of each pair;
        ``n_fallbacks`` counts pairs.
    """
    g = as_genome_space(space)
    max_tries = _check_tries(max_tries)
    P = g.to_curves(parents_a)
    Q = g.to_curves(parents_b)
    if P.shape != Q.shape or P.ndim != 3:
        raise ValueError(
            f"parents must both have shape (m, {g.n_var}), got {P.shape} and {Q.shape}"
        )
    m, k, n = P.shape
    out = np.empty((2, m, k, n))
    pending = np.arange(m)
    n_redraws = 0
    for _ in range(max_tries):
        if len(pending) == 0:
            break
        r = len(pending)
        abs_a, abs_b = rng.uniform(1.0 - mu_abs, 1.0 + mu_abs, size=(2, r, k))
        rel_a, rel_b = rng.uniform(-mu_rel, 1.0 + mu_rel, size=(2, r, k))
        phi_abs = _nodal(abs_a, abs_b, n)
        phi_rel = _nodal(rel_a, rel_b, n)
        p, q = P[pending], Q[pending]
        c1 = phi_abs * (phi_rel * p + (1.0 - phi_rel) * q)
        c2 = phi_abs * (phi_rel * q + (1.0 - phi_rel) * p)
        ok = g.curves_feasible(c1) & g.curves_feasible(c2)
        out[0, pending[ok]] = c1[ok]
        out[1, pending[ok]] = c2[ok]
        n_redraws += int(np.count_nonzero(~ok))
        pending = pending[~ok]
    if len(pending):
        out[0, pending] = move_curves_to_volume(P[pending], g)
        out[1, pending] = move_curves_to_volume(Q[pending], g)
    return OperatorResult(g.to_genome(out), int(len(pending)), n_redraws)


# ---------------------------------------------------------------------------------------------
# A.3 mutation
# ---------------------------------------------------------------------------------------------


def mutate_designs(space, X, rng, *, mu=0.01, max_tries=DEFAULT_MAX_TRIES):
    """A.3: multiply each curve by a linear factor ``phi_i`` in ``[1 - mu, 1 + mu]`` (model.md §5).

    Per curve ``phi_A, phi_B`` uniform in ``[1 - mu, 1 + mu]``, interpolated over the nodes,
    ``F_i <- phi_i F_i``; if the constraints fail, both (all) curves are redrawn, at most
    ``max_tries`` times; then the original is kept (moved towards the minima if its volume
    is exceeded).

    Parameters
    ----------
    space : GenomeSpace or DesignSpace
    X : array_like, shape (m, k n)
        Genomes to mutate (not modified).
    rng : numpy.random.Generator
    mu : float
        Range of the factor (paper Table 11: 0.01).
    max_tries : int

    Returns
    -------
    OperatorResult
        ``X`` shape (m, k n).
    """
    g = as_genome_space(space)
    max_tries = _check_tries(max_tries)
    C = g.to_curves(X)
    if C.ndim != 3:
        raise ValueError(f"X must have shape (m, {g.n_var}), got {np.shape(X)}")
    m, k, n = C.shape
    out = np.empty_like(C)
    pending = np.arange(m)
    n_redraws = 0
    for _ in range(max_tries):
        if len(pending) == 0:
            break
        phi_a, phi_b = rng.uniform(1.0 - mu, 1.0 + mu, size=(2, len(pending), k))
        trial = _nodal(phi_a, phi_b, n) * C[pending]
        ok = g.curves_feasible(trial)
        out[pending[ok]] = trial[ok]
        n_redraws += int(np.count_nonzero(~ok))
        pending = pending[~ok]
    if len(pending):
        out[pending] = move_curves_to_volume(C[pending], g)
    return OperatorResult(g.to_genome(out), int(len(pending)), n_redraws)


# ---------------------------------------------------------------------------------------------
# repair (for DE, PSO, ... whose own operators ignore curvature and volume)
# ---------------------------------------------------------------------------------------------


def repair_designs(space, X, *, max_sweeps=50):
    """Move genomes onto the feasible set: box, then curvature, then volume.

    1. Clip to the box.
    2. Curvature: at most ``max_sweeps`` damped relaxation sweeps move every interior node
       whose second difference ``d_i`` exceeds ``c`` half-way towards removing its excess
       (``F_i += (d_i - sign(d_i) c) / 4``): each new value is a convex combination of old
       ones, so the box holds. If a violation remains, the guaranteed last resort scales the
       curve's deviation from its mean, ``F <- m + t (F - m)`` with ``t = min(1, c / max|d|)``:
       second differences scale by ``t``, the box holds (``m`` lies in the box).
    3. Volume: :func:`~peelshape.geometry.move_curves_to_volume` (keeps box and curvature).

    Deterministic, no random numbers; feasible genomes are returned unchanged.

    Parameters
    ----------
    space : GenomeSpace or DesignSpace
    X : array_like, shape (m, k n)
    max_sweeps : int
        Relaxation sweeps before the shrink.

    Returns
    -------
    RepairResult
    """
    g = as_genome_space(space)
    X0 = np.asarray(X, dtype=float)
    C = np.array(g.to_curves(X0), copy=True)
    if C.ndim != 3:
        raise ValueError(f"X must have shape (m, {g.n_var}), got {X0.shape}")
    lo, hi = g.lower[:, None], g.upper[:, None]
    C = np.clip(C, lo, hi)
    shrunk = np.zeros(len(C), dtype=bool)
    # aim slightly inside the bound so that round-off cannot undo the repair
    c = (g.step_max * (1.0 - 1e-12))[:, None]  # (k, 1); inf for unconstrained curves
    if g.n_nodes >= 3 and np.any(np.isfinite(c)):
        for _ in range(max_sweeps):
            d = C[..., 2:] - 2.0 * C[..., 1:-1] + C[..., :-2]
            excess = np.sign(d) * np.maximum(np.abs(d) - c, 0.0)
            if not np.any(excess):
                break
            C[..., 1:-1] += 0.25 * excess
        d = np.abs(C[..., 2:] - 2.0 * C[..., 1:-1] + C[..., :-2])
        with np.errstate(divide="ignore", invalid="ignore"):
            t = np.where(d > c, c / d, 1.0).min(axis=-1, keepdims=True)  # (m, k, 1)
        need = t[..., 0] < 1.0
        if np.any(need):
            mean = np.clip(C.mean(axis=-1, keepdims=True), lo, hi)
            C = np.where(t < 1.0, mean + t * (C - mean), C)
            shrunk |= need.any(axis=-1)
    if g.has_volume:
        over = ~g.volume_ok(C)
        if np.any(over):
            C[over] = move_curves_to_volume(C[over], g)
            shrunk |= over
    Xr = g.to_genome(C)
    n_repaired = int(np.count_nonzero(np.any(Xr != X0, axis=-1)))
    return RepairResult(Xr, n_repaired, int(np.count_nonzero(shrunk)))


#: Kernel registry, name -> function (for configs; code passes the functions themselves).
KERNELS = {
    "paper_sampling": sample_designs,
    "paper_crossover": crossover_pairs,
    "paper_mutation": mutate_designs,
    "design_repair": repair_designs,
}
