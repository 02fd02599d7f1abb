"""How many designs a generation's repairs changed (the runs' log columns)."""

from __future__ import annotations

import numpy as np

__all__ = ["repair_counts"]


def repair_counts(algorithm, off, totals):
    """Repairs of the last generation: ``(fallbacks, repaired, totals)``.

    ``fallbacks``: last resorts (PaperGA: retry budgets exhausted, docs/model.md §5; a
    :class:`~peelshape.operators.DesignRepair`: curvature shrinks or volume moves; a problem
    that repairs: the same for its repair of ``off``); ``repaired``: designs a repair changed.
    An algorithm with its own count has a ``repair_counts(off, totals)`` method (PaperGA).

    Parameters
    ----------
    algorithm : pymoo.core.algorithm.Algorithm
        After a generation (``algorithm.off`` its evaluated offspring).
    off : pymoo.core.population.Population or None
        This generation's evaluated individuals.
    totals : tuple of int
        Running counts of the repair operator as returned last time (``(0, 0)`` at first).

    Returns
    -------
    tuple
        ``fallbacks``, ``repaired`` and the new running counts (None: nothing to keep).
    """
    own = getattr(algorithm, "repair_counts", None)
    if own is not None:
        return own(off, totals)
    rep = getattr(algorithm, "repair", None)
    if hasattr(rep, "n_shrunk") and hasattr(rep, "n_repaired"):  # DesignRepair counts its own
        now = (rep.n_shrunk, rep.n_repaired)
        return now[0] - totals[0], now[1] - totals[1], now
    problem = algorithm.problem
    if getattr(problem, "repair", False) and off is not None and len(off):
        from peelshape.operators.kernels import repair_designs

        X = np.asarray(off.get("X"), dtype=float)
        ok = np.all(np.isfinite(X), axis=1)
        res = repair_designs(problem.design_space, X[ok]) if np.any(ok) else None
        return (res.n_shrunk if res else 0), (res.n_repaired if res else 0), None
    return 0, 0, None
