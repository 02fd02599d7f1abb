"""Strip geometry: design meshes, volume, curvature, constraints, benchmark shapes.

Pure numpy (no pymoo): the optimisation layers build on this module, the simulator may use
:func:`volume` and the benchmark shapes.

Conventions (docs/model.md §4-5)
-------------------------
* A *curve* is a vector of ``n`` nodal values ``F_1..F_n`` on an equal-element optimisation
  mesh of ``n - 1`` elements of length ``L_opt = L / (n - 1)``, interpolated linearly.
* A *genome* is ``k`` curves stored flat, curve after curve: for the strip (``k = 2``)
  ``X = [H_1..H_n, W_1..W_n]``, shape ``(..., 2n)``. Internally the operators use the curve
  view ``C``, shape ``(..., k, n)``; :meth:`GenomeSpace.to_curves` / :meth:`GenomeSpace.to_genome`
  convert (a reshape, no copy).
* Constraints are expressed as ``G <= 0`` (pymoo convention), each normalised by its bound.

Tolerance (docs/model.md §5 "Tolerance")
-------------------------------
Every constraint check in the package (sampling, operators, problems, tests) goes through
:data:`CONSTRAINT_RTOL`: a check ``a <= b`` passes if ``a <= b + CONSTRAINT_RTOL * max(|b|, 1)``
(and ``a >= b`` if ``a >= b - CONSTRAINT_RTOL * max(|b|, 1)``); see :func:`tolerance`.
:meth:`GenomeSpace.constraint_values` already contains this slack, so ``G <= 0`` there is the
same test as :meth:`GenomeSpace.is_feasible` (pymoo counts ``CV = sum(max(G, 0))``).
"""

from __future__ import annotations

import math
import numbers
import warnings
from dataclasses import dataclass
from typing import Callable

import numpy as np

__all__ = [
    "CONSTRAINT_RTOL",
    "tolerance",
    "design_nodes",
    "volume",
    "volume_gradient",
    "interval_weights",
    "second_differences",
    "CurveSpec",
    "ProductVolume",
    "GenomeSpace",
    "DesignSpace",
    "BENCHMARK_FAMILIES",
    "benchmark_profile",
    "benchmark_shape",
    "move_to_volume",
    "move_curves_to_volume",
]

#: The one relative tolerance of every constraint check (docs/model.md §5 "Tolerance").
CONSTRAINT_RTOL = 1e-9


def tolerance(bound):
    """Slack allowed on a constraint with bound ``b``: ``CONSTRAINT_RTOL * max(|b|, 1)``.

    Parameters
    ----------
    bound : float or ndarray
        The bound ``b`` of a check ``a <= b`` or ``a >= b``.

    Returns
    -------
    float or ndarray
        Same shape as ``bound``.
    """
    return CONSTRAINT_RTOL * np.maximum(np.abs(bound), 1.0)


# ---------------------------------------------------------------------------------------------
# meshes and measures
# ---------------------------------------------------------------------------------------------


def design_nodes(n_el, length):
    """Nodal arc lengths of an equal-element mesh.

    Parameters
    ----------
    n_el : int
        Number of elements (>= 1).
    length : float
        Strip length ``L``.

    Returns
    -------
    ndarray, shape (n_el + 1,)
        ``S_i = i L / n_el``.
    """
    if int(n_el) != n_el or n_el < 1:
        raise ValueError(f"n_el must be an integer >= 1, got {n_el!r}")
    return np.linspace(0.0, float(length), int(n_el) + 1)


def volume(H, W, length):
    """Exact volume of a strip with linearly interpolated H and W (docs/model.md §4).

    ``V = sum_e L_e / 6 (2 H_a W_a + H_a W_b + H_b W_a + 2 H_b W_b)`` over the elements
    ``(a, b)`` of the equal-element mesh: the exact integral of the product of the two
    piecewise-linear interpolants. This formula, and no other, is used for the volume
    constraint, the benchmark ``c_H`` and every reported ``V / V_max``.

    Parameters
    ----------
    H, W : array_like, shape (..., n)
        Nodal heights and widths (broadcast against each other), ``n >= 2``.
    length : float
        Strip length ``L``; ``L_e = L / (n - 1)``.

    Returns
    -------
    ndarray, shape (...)
        Volume per batch entry.
    """
    H, W = np.broadcast_arrays(np.asarray(H, dtype=float), np.asarray(W, dtype=float))
    n = H.shape[-1]
    if n < 2:
        raise ValueError(f"volume needs at least 2 nodes per curve, got {n}")
    L_e = float(length) / (n - 1)
    Ha, Hb, Wa, Wb = H[..., :-1], H[..., 1:], W[..., :-1], W[..., 1:]
    return L_e / 6.0 * np.sum(2 * Ha * Wa + Ha * Wb + Hb * Wa + 2 * Hb * Wb, axis=-1)


def volume_gradient(H, W, length):
    """Gradient of :func:`volume` with respect to the nodal values (exact).

    On element ``(a, b)``: ``dV/dH_a = L_e/6 (2 W_a + W_b)``, ``dV/dH_b = L_e/6 (W_a + 2 W_b)``,
    and the same with H and W exchanged.

    Parameters
    ----------
    H, W : array_like, shape (..., n)
        Nodal heights and widths (broadcast against each other), ``n >= 2``.
    length : float
        Strip length ``L``.

    Returns
    -------
    dV_dH, dV_dW : ndarray, shape (..., n)
    """
    H, W = np.broadcast_arrays(np.asarray(H, dtype=float), np.asarray(W, dtype=float))
    n = H.shape[-1]
    if n < 2:
        raise ValueError(f"volume needs at least 2 nodes per curve, got {n}")
    c = float(length) / (n - 1) / 6.0

    def grad(G):                    # dV/dF for the other curve G
        out = np.zeros(G.shape)
        out[..., :-1] += c * (2.0 * G[..., :-1] + G[..., 1:])
        out[..., 1:] += c * (G[..., :-1] + 2.0 * G[..., 1:])
        return out

    return grad(W), grad(H)


def interval_weights(n, length, start, end):
    """Weights of the exact integral of a linear interpolant over ``[start, end]``.

    ``int_start^end F dS = w @ F`` for nodal values ``F`` (n,) on the equal-element mesh of
    ``[0, length]`` (e.g. the adhesive width ``A_c`` for ``[L - L_c, L]``).

    Parameters
    ----------
    n : int
        Nodes (>= 2).
    length : float
        Curve length.
    start, end : float
        ``0 <= start <= end <= length``.

    Returns
    -------
    ndarray, shape (n,)
        ``w_i = int_start^end N_i dS`` of the hat functions ``N_i``.
    """
    S = design_nodes(n - 1, length)
    h = S[1] - S[0]
    lo = np.clip(start, S[:-1], S[1:]) - S[:-1]     # overlap of each element, local coords
    hi = np.clip(end, S[:-1], S[1:]) - S[:-1]
    right = (hi**2 - lo**2) / (2.0 * h)             # int N_{j+1} over the overlap
    w = np.zeros(n)
    w[1:] += right
    w[:-1] += (hi - lo) - right
    return w


def second_differences(F, length):
    """Discrete curvature measure ``|F_{i+1} - 2 F_i + F_{i-1}| / L_opt²`` (docs/model.md §4).

    Parameters
    ----------
    F : array_like, shape (..., n)
        Nodal values.
    length : float
        Curve length; ``L_opt = length / (n - 1)``.

    Returns
    -------
    ndarray, shape (..., n - 2)
        One value per interior node ``i = 2..n-1`` (empty for ``n < 3``).
    """
    F = np.asarray(F, dtype=float)
    n = F.shape[-1]
    if n < 3:
        return np.zeros(F.shape[:-1] + (0,))
    L_opt = float(length) / (n - 1)
    return np.abs(F[..., 2:] - 2.0 * F[..., 1:-1] + F[..., :-2]) / L_opt**2


# ---------------------------------------------------------------------------------------------
# generic genome description: k curves x n nodes
# ---------------------------------------------------------------------------------------------


#: Largest section height per strip length: the model is a beam (its sections stay plane), so
#: a strip at least twice as long as it is thick (the paper's H_max = 40 is L / 5).
MAX_HEIGHT_RATIO = 0.5
#: Smallest section height and width (L0 = 1 nm): two atomic spacings; a thinner or narrower
#: strip is no continuum (a width scaled by 1e-6 from nanometres to millimetres lands here).
MIN_SECTION = 0.5


def check_section(name, values, length, kind):
    """Raise ValueError unless the section ``kind`` values ("height" or "width") of a strip
    of ``length`` are physical: each at least :data:`MIN_SECTION`, a height at most
    ``MAX_HEIGHT_RATIO * length``; the message names the field ``name``, the value and the
    range."""
    arr = np.asarray(values, dtype=float).reshape(-1)
    lo = MIN_SECTION
    hi = MAX_HEIGHT_RATIO * length if kind == "height" else math.inf
    bad = arr[~((arr >= lo) & (arr <= hi))]
    if bad.size:
        limit = (f"in [{lo:g}, {hi:g}] L0 (at least {lo:g} nm, two atomic spacings; at most "
                 f"{MAX_HEIGHT_RATIO:g} L = {hi:g}: a beam is longer than thick)"
                 if kind == "height" else
                 f">= {lo:g} L0 (L0 = 1 nm; two atomic spacings: narrower is no continuum strip)")
        raise ValueError(f"{name} must be a section {kind} {limit}, got {float(bad[0])!r}")


def _check_finite(name, value):
    if not isinstance(value, numbers.Real) or isinstance(value, bool) or not math.isfinite(value):
        raise ValueError(f"{name} must be a finite number, got {value!r}")


@dataclass(frozen=True)
class CurveSpec:
    """Bounds of one curve of the genome.

    Parameters
    ----------
    lower, upper : float
        Box ``lower <= F_i <= upper`` (``lower < upper``).
    curv_max : float or None
        Bound ``F''_max`` on ``|F_{i+1} - 2 F_i + F_{i-1}| / L_opt²``; None: no curvature
        constraint (the eq. (22) check).
    name : str
        Label used in messages and logs (``"H"``, ``"W"``, ``"x"``).
    """

    lower: float
    upper: float
    curv_max: float | None = None
    name: str = "F"

    def __post_init__(self):
        _check_finite(f"{self.name} lower bound", self.lower)
        _check_finite(f"{self.name} upper bound", self.upper)
        if not self.lower < self.upper:
            raise ValueError(
                f"{self.name} bounds must satisfy lower < upper, got lower={self.lower!r}, "
                f"upper={self.upper!r}"
            )
        if self.curv_max is not None:
            _check_finite(f"{self.name} curv_max", self.curv_max)
            if self.curv_max <= 0:
                raise ValueError(f"{self.name} curv_max must be > 0 or None, got {self.curv_max!r}")


@dataclass(frozen=True)
class ProductVolume:
    """Volume of a genome whose curves 0 and 1 are H and W: :func:`volume` (picklable).

    Parameters
    ----------
    length : float
        Strip length ``L``.
    """

    length: float

    #: The curves the volume depends on (further curves, e.g. a modulus, do not enter it).
    curves = (0, 1)

    def __call__(self, C):
        """Volume of curves ``C``, shape (..., k, n) -> shape (...)."""
        return volume(C[..., 0, :], C[..., 1, :], self.length)

    def gradient(self, C):
        """``dV/dC``, shape (..., k, n) -> (..., k, n) (:func:`volume_gradient`; zero on the
        curves after H and W)."""
        C = np.asarray(C, dtype=float)
        out = np.zeros_like(C)
        out[..., 0, :], out[..., 1, :] = volume_gradient(C[..., 0, :], C[..., 1, :],
                                                         self.length)
        return out


@dataclass(frozen=True)
class GenomeSpace:
    """``k`` curves of ``n`` nodal values with box, curvature and an optional volume bound.

    This is what the operators (docs/model.md §5 A.1-A.3) and the repair work on; the strip problem
    builds it from :class:`DesignSpace` (:attr:`DesignSpace.genome`), the eq. (22) check uses
    one curve of one node with no curvature or volume constraint.

    Parameters
    ----------
    curves : tuple of CurveSpec
        One entry per curve, in genome order.
    n_nodes : int
        Nodes per curve ``n`` (>= 1).
    spacing : float
        Node spacing ``L_opt`` (enters the curvature measure).
    volume_fn : callable or None
        ``volume_fn(C)`` with ``C`` shape (..., k, n) returns shape (...). It must be
        non-decreasing in every nodal value and at most quadratic along rays
        ``F_min + t (F - F_min)`` (true for :class:`ProductVolume`), see
        :func:`move_curves_to_volume`. None: no volume constraint.
    volume_max : float or None
        ``V_max``; required when ``volume_fn`` is given.
    """

    curves: tuple
    n_nodes: int
    spacing: float = 1.0
    volume_fn: Callable | None = None
    volume_max: float | None = None

    def __post_init__(self):
        if len(self.curves) == 0 or not all(isinstance(c, CurveSpec) for c in self.curves):
            raise ValueError(f"curves must be a non-empty tuple of CurveSpec, got {self.curves!r}")
        object.__setattr__(self, "curves", tuple(self.curves))
        if isinstance(self.n_nodes, bool) or int(self.n_nodes) != self.n_nodes or self.n_nodes < 1:
            raise ValueError(f"n_nodes must be an integer >= 1, got {self.n_nodes!r}")
        _check_finite("spacing", self.spacing)
        if self.spacing <= 0:
            raise ValueError(f"spacing must be > 0, got {self.spacing!r}")
        if (self.volume_fn is None) != (self.volume_max is None):
            raise ValueError("volume_fn and volume_max must be given together")

    # ---- sizes and bounds ---------------------------------------------------------------

    @property
    def n_curves(self):
        """Number of curves ``k``."""
        return len(self.curves)

    @property
    def n_var(self):
        """Genome length ``k n``."""
        return self.n_curves * self.n_nodes

    @property
    def has_volume(self):
        """Whether the volume constraint is active."""
        return self.volume_fn is not None

    @property
    def lower(self):
        """Per-curve lower bounds, shape (k,)."""
        return np.array([c.lower for c in self.curves], dtype=float)

    @property
    def upper(self):
        """Per-curve upper bounds, shape (k,)."""
        return np.array([c.upper for c in self.curves], dtype=float)

    @property
    def curv_max(self):
        """Per-curve curvature bounds, shape (k,); ``inf`` where a curve has none."""
        return np.array([np.inf if c.curv_max is None else c.curv_max for c in self.curves])

    @property
    def step_max(self):
        """Per-curve bound on the change of slope per node, ``c = F''_max L_opt²``, shape (k,).

        ``inf`` for curves without a curvature constraint. This is the ``c`` of
        docs/model.md §5 A.1.
        """
        return self.curv_max * self.spacing**2

    @property
    def curve_bounds(self):
        """``(lower, upper, step_max)``, each shape (k,): what the A.1 draw needs per curve."""
        return self.lower, self.upper, self.step_max

    @property
    def xl(self):
        """Lower bounds of the flat genome, shape (k n,)."""
        return np.repeat(self.lower, self.n_nodes)

    @property
    def xu(self):
        """Upper bounds of the flat genome, shape (k n,)."""
        return np.repeat(self.upper, self.n_nodes)

    @property
    def n_curv_constr(self):
        """Curvature constraints per constrained curve, ``max(n - 2, 0)``."""
        return max(self.n_nodes - 2, 0)

    @property
    def n_constr(self):
        """Length of :meth:`constraint_values`: volume (0 or 1) + ``n - 2`` per curved curve."""
        n_curved = sum(c.curv_max is not None for c in self.curves)
        return int(self.has_volume) + n_curved * self.n_curv_constr

    # ---- layout ---------------------------------------------------------------------------

    def to_curves(self, X):
        """Curve view of genomes: shape (..., k n) -> (..., k, n)."""
        X = np.asarray(X, dtype=float)
        if X.shape[-1] != self.n_var:
            raise ValueError(
                f"genome must have {self.n_var} entries on its last axis, got {X.shape}"
            )
        return X.reshape(X.shape[:-1] + (self.n_curves, self.n_nodes))

    def to_genome(self, C):
        """Flat genomes from curves: shape (..., k, n) -> (..., k n)."""
        C = np.asarray(C, dtype=float)
        return C.reshape(C.shape[:-2] + (self.n_var,))

    # ---- measures and checks on the curve view ------------------------------------------

    def volume_of(self, C):
        """Volume of curves ``C`` (..., k, n) -> (...); zeros if there is no volume function."""
        if self.volume_fn is None:
            return np.zeros(np.shape(C)[:-2])
        return np.asarray(self.volume_fn(C), dtype=float)

    def _curvature_g(self, C):
        """Normalised curvature constraints, list of arrays (..., n - 2), one per curved curve."""
        out = []
        for j, spec in enumerate(self.curves):
            if spec.curv_max is None:
                continue
            F = C[..., j, :]
            if self.n_nodes < 3:
                out.append(np.zeros(F.shape[:-1] + (0,)))
                continue
            curv = np.abs(F[..., 2:] - 2.0 * F[..., 1:-1] + F[..., :-2]) / self.spacing**2
            b = spec.curv_max
            out.append((curv - b - tolerance(b)) / b)
        return out

    def _volume_g(self, C):
        """Normalised volume constraint, shape (...) (only when :attr:`has_volume`)."""
        b = self.volume_max
        return (self.volume_of(C) - b - tolerance(b)) / b

    def box_ok(self, C):
        """Box check within the tolerance, (..., k, n) -> bool (...)."""
        lo, hi = self.lower[:, None], self.upper[:, None]
        ok = (C >= lo - tolerance(lo)) & (C <= hi + tolerance(hi))
        return np.all(ok, axis=(-2, -1))

    def curvature_ok(self, C):
        """Curvature check within the tolerance, (..., k, n) -> bool (...)."""
        ok = np.ones(np.shape(C)[:-2], dtype=bool)
        for g in self._curvature_g(C):
            ok &= np.all(g <= 0.0, axis=-1)
        return ok

    def volume_ok(self, C):
        """Volume check within the tolerance, (..., k, n) -> bool (...)."""
        if not self.has_volume:
            return np.ones(np.shape(C)[:-2], dtype=bool)
        return self._volume_g(C) <= 0.0

    def curves_feasible(self, C):
        """Box, curvature and volume, (..., k, n) -> bool (...)."""
        return self.box_ok(C) & self.curvature_ok(C) & self.volume_ok(C)

    # ---- flat-genome interface ------------------------------------------------------------

    def constraint_values(self, X):
        """Inequality constraints ``G <= 0``, tolerance included.

        Layout: ``[volume (1, if any), curvature of each curved curve (n - 2 each)]``; each
        entry is ``(a - b - tol(b)) / b`` for the check ``a <= b``, i.e. ``V / V_max - 1`` and
        ``curv / curv_max - 1`` less the slack of :func:`tolerance` divided by the bound.
        The box is not part of G (it is the problem's ``xl``/``xu``).

        Parameters
        ----------
        X : array_like, shape (..., k n)

        Returns
        -------
        ndarray, shape (..., n_constr)
        """
        C = self.to_curves(X)
        parts = []
        if self.has_volume:
            parts.append(self._volume_g(C)[..., None])
        parts.extend(self._curvature_g(C))
        if not parts:
            return np.zeros(C.shape[:-2] + (0,))
        return np.concatenate(parts, axis=-1)

    def is_feasible(self, X):
        """Box, curvature and volume within the tolerance, shape (..., k n) -> bool (...)."""
        return self.curves_feasible(self.to_curves(X))

    # ---- differentiable form: curvature as pairs of linear constraints ------------------

    @property
    def n_constr_pairs(self):
        """Length of :meth:`constraint_values_pairs`: volume (0 or 1) + ``2 (n - 2)`` per
        curved curve."""
        n_curved = sum(c.curv_max is not None for c in self.curves)
        return int(self.has_volume) + 2 * n_curved * self.n_curv_constr

    def curvature_pair_jacobian(self):
        """Constant Jacobian of the curvature pairs of :meth:`constraint_values_pairs`.

        Returns
        -------
        ndarray, shape (2 n_curved (n - 2), k n)
            Per curved curve, the rows ``+D / (L_opt^2 b)`` then ``-D / (L_opt^2 b)`` with
            ``D`` the (n - 2, n) second-difference matrix, in that curve's columns.
        """
        m = self.n_curv_constr
        D = np.zeros((m, self.n_nodes))
        if m:
            i = np.arange(m)
            D[i, i], D[i, i + 1], D[i, i + 2] = 1.0, -2.0, 1.0
        rows = []
        for j, spec in enumerate(self.curves):
            if spec.curv_max is None:
                continue
            J = np.zeros((2, m, self.n_var))
            block = D / (self.spacing**2 * spec.curv_max)
            J[0, :, j * self.n_nodes:(j + 1) * self.n_nodes] = block
            J[1, :, j * self.n_nodes:(j + 1) * self.n_nodes] = -block
            rows.append(J.reshape(2 * m, self.n_var))
        if not rows:
            return np.zeros((0, self.n_var))
        return np.concatenate(rows, axis=0)

    def constraint_values_pairs(self, X):
        """Inequality constraints ``G <= 0`` with the curvature as linear pairs.

        ``|d_i| <= b`` with ``d_i = (F_{i+1} - 2 F_i + F_{i-1}) / L_opt^2`` is not
        differentiable at ``d_i = 0``; here it is the two linear constraints
        ``(+d_i - b - tol(b)) / b <= 0`` and ``(-d_i - b - tol(b)) / b <= 0``, whose maximum is
        the entry of :meth:`constraint_values` (same feasible set, same tolerance).

        Layout: ``[volume (1, if any), then per curved curve: + pairs (n - 2), - pairs
        (n - 2)]``.

        Parameters
        ----------
        X : array_like, shape (..., k n)

        Returns
        -------
        ndarray, shape (..., n_constr_pairs)
        """
        C = self.to_curves(X)
        parts = []
        if self.has_volume:
            parts.append(self._volume_g(C)[..., None])
        for j, spec in enumerate(self.curves):
            if spec.curv_max is None:
                continue
            F = C[..., j, :]
            d = (F[..., 2:] - 2.0 * F[..., 1:-1] + F[..., :-2]) / self.spacing**2
            b = spec.curv_max
            parts.extend([(d - b - tolerance(b)) / b, (-d - b - tolerance(b)) / b])
        if not parts:
            return np.zeros(C.shape[:-2] + (0,))
        return np.concatenate(parts, axis=-1)

    def constraint_jacobian(self, X):
        """Jacobian of :meth:`constraint_values` (the ``|d_i|`` form).

        Exact wherever every second difference ``d_i != 0``; at ``d_i = 0`` (where the
        constraint is ``-1``, far from active) the row of the ``+d_i`` side is taken. Gradient
        methods should use the pair form (:meth:`constraint_values_pairs`), which is linear.

        Parameters
        ----------
        X : array_like, shape (..., k n)

        Returns
        -------
        ndarray, shape (..., n_constr, k n)
        """
        C = self.to_curves(X)
        J = self.constraint_jacobian_pairs(X)
        m, v = self.n_curv_constr, int(self.has_volume)
        rows = [J[..., :v, :]]
        k = v
        for j, spec in enumerate(self.curves):
            if spec.curv_max is None:
                continue
            F = C[..., j, :]
            d = F[..., 2:] - 2.0 * F[..., 1:-1] + F[..., :-2]
            rows.append(np.where((d >= 0)[..., None], J[..., k:k + m, :],
                                 J[..., k + m:k + 2 * m, :]))
            k += 2 * m
        return np.concatenate(rows, axis=-2)

    def constraint_jacobian_pairs(self, X):
        """Jacobian of :meth:`constraint_values_pairs` (exact).

        The volume row is ``dV/dX / V_max`` (the volume function must have a ``gradient``
        method, as :class:`ProductVolume`); the curvature rows are
        :meth:`curvature_pair_jacobian`.

        Parameters
        ----------
        X : array_like, shape (..., k n)

        Returns
        -------
        ndarray, shape (..., n_constr_pairs, k n)
        """
        C = self.to_curves(X)
        batch = C.shape[:-2]
        curv = np.broadcast_to(self.curvature_pair_jacobian(),
                               batch + (self.n_constr_pairs - int(self.has_volume), self.n_var))
        if not self.has_volume:
            return np.array(curv)
        if not hasattr(self.volume_fn, "gradient"):
            raise ValueError("the volume function has no gradient method")
        dV = self.to_genome(self.volume_fn.gradient(C)) / self.volume_max
        return np.concatenate([dV[..., None, :], curv], axis=-2)


# ---------------------------------------------------------------------------------------------
# the strip's design space (docs/model.md §4, paper Table 11)
# ---------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class DesignSpace:
    """Design space of the strip: nodal H and W on the optimisation mesh (docs/model.md §4),
    and optionally a graded Young's modulus E (relative to the material's, docs/model.md §8).

    Defaults are the paper's Table 11. Genome layout ``X = [H_1..H_n, W_1..W_n]``; with a
    graded modulus ``X = [H_1..H_n, W_1..W_n, E_1..E_n]`` (E has its box and curvature
    bound like H and W and does not enter the volume).

    Parameters
    ----------
    length : float
        Strip length ``L``.
    n_el_opt : int
        Optimisation-mesh elements ``n_el^opt``; ``n = n_el_opt + 1`` nodes per curve.
    H_min, H_max, W_min, W_max : float
        Box bounds.
    H_curv_max, W_curv_max : float
        Curvature bounds ``H''_max``, ``W''_max``.
    V_max : float
        Volume bound.
    E_min, E_max, E_curv_max : float or None
        Box and curvature bound of the relative modulus ``E(S) / E`` (dimensionless; the
        curvature in 1 / length²); all three None (default): no modulus curve, the strip of
        uniform E.

    Raises
    ------
    ValueError
        Naming the field, its value and what is allowed; also when ``L H_min W_min > V_max``
        (no design satisfies the volume bound).

    Warns
    -----
    UserWarning
        When ``V_max >= L H_max W_max``: the volume constraint can never be active.
    """

    length: float = 200.0
    n_el_opt: int = 50
    H_min: float = 8.0
    H_max: float = 40.0
    W_min: float = 5.0
    W_max: float = 300.0
    H_curv_max: float = 1.0 / 16.0
    W_curv_max: float = 7.0 / 16.0
    V_max: float = 6e5
    E_min: float | None = None
    E_max: float | None = None
    E_curv_max: float | None = None

    def __post_init__(self):
        for name in ("length", "H_min", "H_max", "W_min", "W_max", "H_curv_max", "W_curv_max",
                     "V_max"):
            _check_finite(name, getattr(self, name))
        n_el = self.n_el_opt
        if isinstance(n_el, bool) or not isinstance(n_el, (int, np.integer)) or n_el < 1:
            raise ValueError(f"n_el_opt must be an integer >= 1, got {self.n_el_opt!r}")
        if self.length <= 0:
            raise ValueError(f"length must be > 0, got {self.length!r}")
        graded = [getattr(self, f"E_{k}") is not None for k in ("min", "max", "curv_max")]
        if any(graded) and not all(graded):
            raise ValueError(f"E_min, E_max and E_curv_max must be given together (a graded "
                             f"modulus) or all be None, got E_min={self.E_min!r}, "
                             f"E_max={self.E_max!r}, E_curv_max={self.E_curv_max!r}")
        for name in ("E_min", "E_max", "E_curv_max") if all(graded) else ():
            _check_finite(name, getattr(self, name))
        for F in self.curve_names:
            lo, hi = getattr(self, f"{F}_min"), getattr(self, f"{F}_max")
            if not 0 < lo < hi:
                raise ValueError(
                    f"{F}_min must be > 0 and < {F}_max, got {F}_min={lo!r}, {F}_max={hi!r}"
                )
            if F != "E":
                kind = "height" if F == "H" else "width"
                check_section(f"{F}_min", lo, self.length, kind)
                check_section(f"{F}_max", hi, self.length, kind)
            if getattr(self, f"{F}_curv_max") <= 0:
                raise ValueError(
                    f"{F}_curv_max must be > 0, got {getattr(self, f'{F}_curv_max')!r}"
                )
        v_floor = self.length * self.H_min * self.W_min
        if self.V_max <= 0 or v_floor > self.V_max:
            raise ValueError(
                f"V_max must be >= L*H_min*W_min = {v_floor!r} (the smallest possible volume), "
                f"got V_max={self.V_max!r}: no design would satisfy the volume constraint"
            )
        v_ceiling = self.length * self.H_max * self.W_max
        if self.V_max >= v_ceiling:
            warnings.warn(
                f"V_max={self.V_max!r} >= L*H_max*W_max = {v_ceiling!r}: the volume constraint "
                "is inactive",
                UserWarning,
                stacklevel=3,
            )

    # ---- sizes ---------------------------------------------------------------------------

    @property
    def graded(self):
        """Whether the design has a modulus curve E."""
        return self.E_min is not None

    @property
    def curve_names(self):
        """``("H", "W")`` or ``("H", "W", "E")``."""
        return ("H", "W", "E") if self.graded else ("H", "W")

    @property
    def n_nodes(self):
        """Nodes per curve ``n = n_el_opt + 1``."""
        return int(self.n_el_opt) + 1

    @property
    def n_var(self):
        """Genome length ``2 n`` (``3 n`` with a graded modulus)."""
        return len(self.curve_names) * self.n_nodes

    @property
    def n_constr(self):
        """Number of inequality constraints ``1 + k (n - 2)`` (k curves)."""
        return self.genome.n_constr

    @property
    def element_length(self):
        """``L_opt = L / n_el_opt``."""
        return self.length / self.n_el_opt

    @property
    def nodes(self):
        """Nodal arc lengths ``S``, shape (n,)."""
        return design_nodes(self.n_el_opt, self.length)

    @property
    def genome(self):
        """The :class:`GenomeSpace` the operators work on (curves H, W [, E], with volume)."""
        return GenomeSpace(
            curves=tuple(CurveSpec(getattr(self, f"{F}_min"), getattr(self, f"{F}_max"),
                                   getattr(self, f"{F}_curv_max"), F)
                         for F in self.curve_names),
            n_nodes=self.n_nodes,
            spacing=self.element_length,
            volume_fn=ProductVolume(self.length),
            volume_max=self.V_max,
        )

    @property
    def curve_bounds(self):
        """``(lower, upper, step_max)`` of the curves (H, W [, E]), each shape (k,).

        ``step_max = F''_max L_opt²`` is the largest change of slope per node.
        """
        return self.genome.curve_bounds

    @property
    def xl(self):
        """Lower bounds of ``X``, shape (2n,)."""
        return self.genome.xl

    @property
    def xu(self):
        """Upper bounds of ``X``, shape (2n,)."""
        return self.genome.xu

    # ---- layout --------------------------------------------------------------------------

    def split(self, X):
        """``(H, W)`` (graded: ``(H, W, E)``) from genomes ``X`` shape (..., n_var); each
        (..., n) (views)."""
        X = np.asarray(X, dtype=float)
        if X.shape[-1] != self.n_var:
            raise ValueError(f"X must have {self.n_var} entries on its last axis, got {X.shape}")
        n = self.n_nodes
        return tuple(X[..., k * n:(k + 1) * n] for k in range(len(self.curve_names)))

    def join(self, H, W, E=None):
        """Genomes from ``H``, ``W`` (and ``E`` when graded; None there: uniform 1, the
        material's modulus) shape (..., n) -> (..., n_var)."""
        if E is not None and not self.graded:
            raise ValueError("E given, but the design space has no modulus curve (E_min, E_max, "
                             "E_curv_max)")
        parts = [H, W] + ([np.ones(np.shape(H)) if E is None else E] if self.graded else [])
        parts = np.broadcast_arrays(*[np.asarray(p, dtype=float) for p in parts])
        return np.concatenate(parts, axis=-1)

    # ---- measures and checks -------------------------------------------------------------

    def volume(self, X):
        """Volume of genomes ``X`` (..., n_var) -> (...) by the exact formula of
        docs/model.md §4 (H and W; a modulus curve has none)."""
        H, W = self.split(X)[:2]
        return volume(H, W, self.length)

    def constraint_values(self, X):
        """``G <= 0`` feasible, shape (..., 1 + 2 (n - 2)), tolerance included.

        Layout ``[volume (1), H curvature (n - 2), W curvature (n - 2)]``, normalised as
        ``V / V_max - 1`` and ``curv / curv_max - 1`` (less the slack of :func:`tolerance`
        divided by the bound). See :meth:`GenomeSpace.constraint_values`.
        """
        return self.genome.constraint_values(X)

    def is_feasible(self, X):
        """Box, curvature and volume within :data:`CONSTRAINT_RTOL`, (..., 2n) -> bool (...)."""
        return self.genome.is_feasible(X)

    # ---- gradients -------------------------------------------------------------------------

    def volume_gradient(self, X):
        """``dV/dX`` of genomes ``X`` (..., n_var) -> (..., n_var), exact
        (:func:`volume_gradient`; zero on E)."""
        H, W = self.split(X)[:2]
        dH, dW = volume_gradient(H, W, self.length)
        return self.join(dH, dW, np.zeros_like(dH) if self.graded else None)

    @property
    def n_constr_pairs(self):
        """Number of constraints of the pair form, ``1 + 4 (n - 2)``."""
        return self.genome.n_constr_pairs

    def constraint_values_pairs(self, X):
        """``G <= 0`` with the curvature as linear pairs, shape (..., 1 + 4 (n - 2)).

        Layout ``[volume (1), H curvature + (n - 2), H curvature - (n - 2),
        W curvature + (n - 2), W curvature - (n - 2)]``; see
        :meth:`GenomeSpace.constraint_values_pairs`.
        """
        return self.genome.constraint_values_pairs(X)

    def constraint_jacobian_pairs(self, X):
        """Jacobian of :meth:`constraint_values_pairs`, shape (..., 1 + 4 (n - 2), 2n) (exact;
        the curvature rows are constant)."""
        return self.genome.constraint_jacobian_pairs(X)

    def constraint_jacobian(self, X):
        """Jacobian of :meth:`constraint_values`, shape (..., 1 + 2 (n - 2), 2n); see
        :meth:`GenomeSpace.constraint_jacobian` (one-sided where a second difference is 0)."""
        return self.genome.constraint_jacobian(X)


# ---------------------------------------------------------------------------------------------
# volume fallback (docs/model.md §5 "Retry budgets")
# ---------------------------------------------------------------------------------------------


def move_curves_to_volume(C, space):
    """Shrink all curves towards their minima until the volume bound holds (docs/model.md §5).

    ``F <- F_min + t (F - F_min)`` for every curve the volume depends on
    (``volume_fn.curves`` if it says, e.g. not a modulus curve; else every curve) with one
    ``t`` per genome, the largest in
    ``[0, 1]`` with ``V <= V_max``. Scaling the deviation from a constant keeps box and
    curvature (second differences scale by ``t <= 1``). ``V(t)`` is quadratic in ``t`` for the
    strip's bilinear volume: its coefficients come from ``V`` at ``t = 0, 1/2, 1`` and the root
    in closed form; the result is then re-checked with the shared tolerance and ``t`` bisected
    down where round-off (or a volume that is not quadratic) made it fail.

    Parameters
    ----------
    C : array_like, shape (..., k, n)
        Curves, assumed to lie in the box (``F >= F_min``).
    space : GenomeSpace

    Returns
    -------
    ndarray, shape (..., k, n)
        New array; unchanged entries where the volume already holds or there is no volume
        constraint. If even ``t = 0`` violates the bound (impossible for a validated
        :class:`DesignSpace`), ``t = 0`` is returned.
    """
    C = np.array(C, dtype=float, copy=True)
    if not space.has_volume:
        return C
    batch = C.shape[:-2]
    Cf = C.reshape((-1,) + C.shape[-2:])
    fmin = space.lower[:, None]
    dev = Cf - fmin
    # curves the volume does not depend on (a modulus) stay as they are
    keep = np.ones(Cf.shape[-2], dtype=bool)
    keep[list(getattr(space.volume_fn, "curves", range(Cf.shape[-2])))] = False
    fmin = np.where(keep[:, None], Cf, fmin)        # (N, k, n)
    dev = np.where(keep[:, None], 0.0, dev)
    v_max = space.volume_max
    limit = v_max + tolerance(v_max)

    def vol(t):
        return space.volume_of(fmin + t[:, None, None] * dev)

    ones = np.ones(len(Cf))
    v1 = vol(ones)
    bad = v1 > limit
    if np.any(bad):
        idx = np.flatnonzero(bad)
        dv = dev[idx]

        def vol_sub(t):
            return space.volume_of(fmin[idx] + t[:, None, None] * dv)

        m = len(idx)
        v0 = vol_sub(np.zeros(m))
        vh = vol_sub(np.full(m, 0.5))
        va = v1[idx]
        # V(t) = v0 + b t + a t²  through t = 0, 1/2, 1
        a = 2.0 * (va - 2.0 * vh + v0)
        b = va - v0 - a
        r = np.maximum(v_max - v0, 0.0)  # >= 0 for a feasible setting
        disc = np.sqrt(np.maximum(b * b + 4.0 * a * r, 0.0))
        denom = b + disc
        with np.errstate(divide="ignore", invalid="ignore"):
            # stable form of the positive root of a t² + b t - r = 0
            t = np.where(denom > 0, 2.0 * r / np.where(denom > 0, denom, 1.0), 0.0)
        t = np.clip(t, 0.0, 1.0)
        # guard: round-off may leave V a hair above the limit; bisect between t = 0 (feasible
        # for a valid setting) and t, keeping the feasible end
        ok = vol_sub(t) <= limit
        if not np.all(ok):
            lo, hi = np.zeros(m), t.copy()
            for _ in range(60):
                mid = 0.5 * (lo + hi)
                ok_mid = vol_sub(mid) <= limit
                lo = np.where(ok_mid, mid, lo)
                hi = np.where(ok_mid, hi, mid)
            t = np.where(ok, t, lo)
        Cf[idx] = fmin[idx] + t[:, None, None] * dv
    return Cf.reshape(batch + C.shape[-2:])


def move_to_volume(H, W, space):
    """The volume fallback of docs/model.md §5 for the strip: see :func:`move_curves_to_volume`.

    Parameters
    ----------
    H, W : array_like, shape (..., n)
    space : DesignSpace

    Returns
    -------
    H, W : ndarray, shape (..., n)
        ``F_min + t (F - F_min)`` with the largest ``t`` in [0, 1] giving ``V <= V_max``.
    """
    H, W = np.broadcast_arrays(np.asarray(H, dtype=float), np.asarray(W, dtype=float))
    C = move_curves_to_volume(np.stack([H, W], axis=-2), space.genome)
    return C[..., 0, :], C[..., 1, :]


# ---------------------------------------------------------------------------------------------
# the 25 benchmark shapes (docs/model.md §3, paper Sect. 4.1)
# ---------------------------------------------------------------------------------------------

#: The five curve families, in the order of docs/model.md §3.
BENCHMARK_FAMILIES = ("I", "II", "III", "IV", "V")


def benchmark_profile(family, c, d, S, length):
    """One benchmark curve ``F^(family)(S)`` (docs/model.md §3).

    ``F^(I) = c - d cos(pi S/L) L/2``, ``F^(II) = c + d (S - L/2)``, ``F^(III) = c``,
    ``F^(IV) = c - d (S - L/2)``, ``F^(V) = c + d cos(pi S/L) L/2``.

    Parameters
    ----------
    family : {"I", "II", "III", "IV", "V"}
    c, d : float
        The family parameters ``c_F``, ``d_F``.
    S : array_like, shape (m,)
        Arc lengths.
    length : float
        Strip length ``L``.

    Returns
    -------
    ndarray, shape (m,)
    """
    S = np.asarray(S, dtype=float)
    L = float(length)
    if family == "I":
        return c - d * np.cos(np.pi * S / L) * 0.5 * L
    if family == "II":
        return c + d * (S - 0.5 * L)
    if family == "III":
        return np.full_like(S, float(c))
    if family == "IV":
        return c - d * (S - 0.5 * L)
    if family == "V":
        return c + d * np.cos(np.pi * S / L) * 0.5 * L
    raise ValueError(f"family must be one of {BENCHMARK_FAMILIES}, got {family!r}")


def benchmark_shape(
    height_family,
    width_family,
    n_el_design=20,
    length=200.0,
    volume=7.5e5,
    c_W=150.0,
    d_W=0.5,
    d_H=0.1,
):
    """A benchmark strip (docs/model.md §3): nodal H, W on the design mesh and the solved ``c_H``.

    ``H = c_H + d_H g(S)`` is affine in ``c_H`` and the volume formula bilinear, so
    ``V(c_H) = c_H V(1, W) + V(d_H g, W)`` and ``c_H`` follows exactly.

    Parameters
    ----------
    height_family, width_family : {"I", "II", "III", "IV", "V"}
    n_el_design : int
        Elements of the design mesh (20 in the paper; the §3 table needs it).
    length : float
        Strip length ``L``.
    volume : float
        Target volume (7.5e5 for all 25 shapes).
    c_W, d_W, d_H : float
        Family parameters.

    Returns
    -------
    S : ndarray, shape (n_el_design + 1,)
    H, W : ndarray, shape (n_el_design + 1,)
    c_H : float
    """
    # NB: the parameter named ``volume`` shadows the module function inside this body
    vol = globals()["volume"]
    S = design_nodes(n_el_design, length)
    W = benchmark_profile(width_family, c_W, d_W, S, length)
    shape = benchmark_profile(height_family, 0.0, d_H, S, length)
    c_H = (volume - vol(shape, W, length)) / vol(np.ones_like(S), W, length)
    H = shape + c_H
    return S, H, W, float(c_H)
