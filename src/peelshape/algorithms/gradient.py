"""Gradient-based shape optimisation: nlopt's MMA / CCSAQ / SLSQP as a resumable pymoo Algorithm.

:class:`GradientDescent` runs one local optimisation per start, each with the exact gradients of
the peel problems (``dF``, docs/model.md §7) and the exact geometric constraints:

- variables scaled to the unit box, ``z = (x - xl) / (xu - xl)`` (box bounds ``0 <= z <= 1``);
- volume and curvature as nlopt inequality constraints, the curvature as the linear pairs
  ``+-d_i <= b`` (:meth:`~peelshape.geometry.DesignSpace.constraint_values_pairs`; ``|d_i|`` is
  not differentiable at 0), with their exact Jacobian;
- trial points are peeled even where they overshoot volume or curvature a little (the
  problem's ``peel_infeasible``; only designs that keep the geometry count as results);
- with ``bound_humps = k``, the bound formulation of Pi_int^max (docs/model.md §7): an extra
  variable t (last) in Psi instead of the normalised maximum, and the k highest humps of
  Pi_int(u) as constraints ``hump_j <= t`` (the problem's ``humps``, ``d_humps``);
- a design that does not detach (or whose sensitivities cannot be formed, ``grad_status`` 2)
  is told ``failed_value`` with a zero gradient: MMA and CCSAQ are conservative (a trial point
  above the approximation makes them shrink the step and try again: backtracking), SLSQP's
  line search backtracks on it.

nlopt's ``optimize`` is a blocking call; here each start's nlopt runs in a thread of its own and
asks for one point at a time: every generation of the algorithm evaluates the pending point of
every running start together (the runner peels them in parallel) and answers each start.
Every answer is journalled with the start. The journal is the state that pickles: a resumed run
(checkpoint, SIGKILL) restarts nlopt from its initial point and replays the journal (nlopt is
deterministic, so it asks for the journalled points again, bit for bit: checked, a divergence
raises) until it asks for a new point, so the run ends exactly as an uninterrupted one.

At the end, :meth:`GradientDescent.kkt_report` checks first-order optimality of each start's
best design: the active constraints (volume, curvature pairs and box bounds within
``active_tol``), their multipliers ``lambda >= 0`` from non-negative least squares on
``grad f + sum lambda_i grad g_i = 0`` (in the scaled variables), and the residual norm (the
projected gradient) against ``|grad f|``.
"""

from __future__ import annotations

import math
import numbers
import queue
import threading
import time

import numpy as np
from pymoo.core.algorithm import Algorithm
from pymoo.core.evaluator import Evaluator
from pymoo.core.termination import NoTermination
from pymoo.core.population import Population
from pymoo.util.display.single import SingleObjectiveOutput
from pymoo.util.optimum import filter_optimum

from peelshape.algorithms.options import check_number

__all__ = ["METHODS", "GradientDescent", "Hybrid", "StartDesigns", "kkt_check",
           "project_onto_constraints", "resolve_starts"]

#: Method name -> nlopt algorithm.
METHODS = {"mma": "LD_MMA", "ccsaq": "LD_CCSAQ", "slsqp": "LD_SLSQP"}

#: Upper bound of the bound formulation's variable t (the normalised Pi_int^max; the
#: reference strip's is 1), at least 4 times its start.
BOUND_T_MAX = 10.0

#: The KKT check of the bound formulation: humps within this (normalised Pi_int) of the
#: highest are active.
HUMP_ACTIVE = 1e-4

#: nlopt result codes -> text.
_RESULTS = {1: "success", 2: "stopval reached", 3: "ftol reached", 4: "xtol reached",
            5: "maxeval reached", 6: "maxtime reached", -1: "failure",
            -2: "invalid arguments", -3: "out of memory", -4: "roundoff limited",
            -5: "forced stop"}


def _nlopt():
    try:
        import nlopt
    except ImportError as exc:          # a dependency: this is an installation defect
        raise ImportError("the gradient methods need nlopt (pip install nlopt)") from exc
    return nlopt


class _TrialEvaluator(Evaluator):
    """Evaluates with ``peel_infeasible=True``: a trial point slightly outside the volume or
    curvature bound is peeled (its G shows the violation), so the method sees its true cost and
    gradient (SLSQP's full steps overshoot the bilinear volume by up to ~1e-2); ``humps``: the
    bound formulation's humps of Pi_int^max too."""

    humps = 0                  # (a checkpoint written before the bound formulation)

    def __init__(self, humps=0, **kwargs):
        super().__init__(**kwargs)
        self.humps = int(humps)

    def _eval(self, problem, pop, evaluate_values_of, **kwargs):
        if self.humps:
            kwargs["humps"] = self.humps
        super()._eval(problem, pop, evaluate_values_of, peel_infeasible=True, **kwargs)


class _Start:
    """One local optimisation: its nlopt thread, its journal of answers, its outcome."""

    best_told = None           # (a checkpoint written before the bound formulation)

    def __init__(self, index, x0, z0, restarts=0):
        self.index = index
        self.x0 = np.array(x0, dtype=float)
        self.z0 = np.array(z0, dtype=float)   # where the current nlopt segment started
        self.journal = []          # (z, f, g) in the order the current segment's nlopt asked
        self.restarts_left = int(restarts)
        self.n_before = 0          # evaluations of the earlier segments
        self.outcomes = []         # nlopt's outcome of each earlier segment
        self.pending = None        # the point asked for and not answered yet
        self.done = False
        self.outcome = None        # {"code", "result", "message"}
        self.best = None           # (f, z, evaluation index, segment) of the best answer
        self.best_gradient = None
        self.best_told = None      # what nlopt was told at the best design
        self.n_failed = 0
        self.stopped = False       # the last answer stopped the segment (a stall)
        self.initial = None        # the start's own cost (None if its peel failed)
        self._thread = self._ask = self._tell = None

    def __getstate__(self):
        state = self.__dict__.copy()
        state["_thread"] = state["_ask"] = state["_tell"] = None
        return state

    # ---- the nlopt side (in the thread) --------------------------------------------------

    def _run(self, cfg):
        nlopt = _nlopt()
        nz = len(self.z0)
        bound = int(cfg["bound_humps"])
        n = nz + (1 if bound else 0)         # the bound formulation: t, last
        opt = nlopt.opt(getattr(nlopt, METHODS[cfg["method"]]), n)
        replayed = [0]
        last = [None]                        # (z, answer) of the last point answered

        def answer_at(z):
            # what the journal holds for the design part z of nlopt's point: (f, g) or, in
            # the bound formulation, (f without the bounded term, g, humps, their gradients);
            # objective and constraints of one point share one evaluation
            if bound and last[0] is not None and np.array_equal(last[0][0], z):
                return last[0][1]
            k = replayed[0]
            if k < len(self.journal):
                zj, *reply = self.journal[k]
                if not np.array_equal(zj, z):
                    raise RuntimeError(f"start {self.index}: the replay diverged at answer {k} "
                                       "(nlopt asked for another point than the journalled one)")
                if k == len(self.journal) - 1 and self.stopped:
                    raise nlopt.ForcedStop("stalled")      # as the original run was stopped
            else:
                self._ask.put(("eval", np.array(z, dtype=float)))
                reply = self._tell.get()
                if reply is None:
                    raise nlopt.ForcedStop("stopped")
            replayed[0] = k + 1
            last[0] = (np.array(z, dtype=float), reply)
            return reply

        def objective(x, grad):
            f, g, *_ = answer_at(x[:nz])
            if grad.size:
                grad[:nz] = g
                if bound:
                    grad[nz] = 1.0
            return float(f) + (float(x[nz]) if bound else 0.0)

        opt.set_min_objective(objective)
        cons = cfg["constraints"]
        if cons is not None:
            def geometric(result, x, grad):
                if grad.size:
                    gz = np.zeros((len(result), nz))
                    cons(result, x[:nz], gz)
                    grad[:, :nz] = gz
                    grad[:, nz:] = 0.0
                else:
                    cons(result, x[:nz], grad)
            opt.add_inequality_mconstraint(geometric if bound else cons,
                                           np.zeros(cfg["n_constr"]))
        x0, upper = self.z0.copy(), np.ones(n)
        if bound:
            def humps(result, x, grad):
                _, _, h, dh = answer_at(x[:nz])
                result[:] = h - x[nz]
                if grad.size:
                    grad[:, :nz] = dh
                    grad[:, nz] = -1.0

            opt.add_inequality_mconstraint(humps, np.zeros(bound))
            code, message = None, ""
            try:                        # t starts on the highest hump of the start
                h0 = answer_at(self.z0)[2]
            except nlopt.ForcedStop:
                code = -5
            except Exception as exc:  # noqa: BLE001 - handed to the main thread, raised there
                code, message = "error", f"{type(exc).__name__}: {exc}"
            if code is not None:
                self._ask.put(("done", code, message))
                return
            top = float(np.max(h0))
            t0 = top if top > 0 else 1.0
            x0 = np.append(x0, t0)
            upper[nz] = max(BOUND_T_MAX, 4.0 * t0)
        opt.set_lower_bounds(np.zeros(n))
        opt.set_upper_bounds(upper)
        opt.set_maxeval(int(cfg["max_evaluations"]) - self.n_before)
        opt.set_xtol_rel(float(cfg["xtol_rel"]))
        opt.set_ftol_rel(float(cfg["ftol_rel"]))
        code, message = None, ""
        try:
            opt.optimize(x0)
            code = int(opt.last_optimize_result())
        except nlopt.ForcedStop:
            code = -5
        except nlopt.RoundoffLimited:
            code = -4
        except Exception as exc:  # noqa: BLE001 - handed to the main thread, raised there
            code, message = "error", f"{type(exc).__name__}: {exc}"
        self._ask.put(("done", code, message))

    # ---- the algorithm side ---------------------------------------------------------------

    def request(self, cfg):
        """The next point nlopt asks for (scaled), or None when this start has ended."""
        if self.done:
            return None
        resumed = self._thread is None and self.pending is not None
        if self._thread is None:
            self._ask, self._tell = queue.Queue(maxsize=1), queue.Queue(maxsize=1)
            self._thread = threading.Thread(target=self._run, args=(cfg,), daemon=True,
                                            name=f"peelshape-nlopt-{self.index}")
            self._thread.start()
        item = self._ask.get()
        if item[0] == "done":
            _, code, message = item
            self._thread.join()
            self._thread = None
            self.pending = None
            if code == "error":
                raise RuntimeError(f"nlopt, start {self.index}: {message}")
            self.outcome = {"code": code, "result": _RESULTS.get(code, str(code))}
            best_here = self.best is not None and self.best[3] == len(self.outcomes)
            if self.stopped:
                self.outcome = {"code": code, "result": "stalled"}
            if (self.restarts_left > 0 and best_here and code != 5
                    and self.n_before + len(self.journal) < cfg["max_evaluations"]):
                # a fresh nlopt from the best design of this segment (SLSQP's quasi-Newton
                # matrix and MMA's asymptotes start again), within the same budget
                self.restarts_left -= 1
                self.outcomes.append(self.outcome["result"])
                self.n_before += len(self.journal)
                self.z0, self.journal, self.outcome = self.best[1], [], None
                self.stopped = False
                return self.request(cfg)
            self.done = True
            return None
        z = item[1]
        if resumed and not np.array_equal(z, self.pending):
            raise RuntimeError(f"start {self.index}: the resumed run asks for another point "
                               "than the checkpoint's pending one")
        self.pending = z
        return z

    def answer(self, f, g, feasible, failed=False, stall=0, told=None):
        """Answer the pending point: cost ``f`` and gradient ``g`` (scaled variables);
        ``told``: what nlopt is told instead (the bound formulation's tuple), default (f, g)."""
        z = self.pending
        told = (float(f), np.array(g, dtype=float)) if told is None else tuple(told)
        self.journal.append((z, *told))
        self.pending = None
        if feasible and (self.best is None or f < self.best[0]):
            # (cost, z, evaluation index over all segments, segment)
            self.best = (float(f), z, self.n_before + len(self.journal) - 1, len(self.outcomes))
            self.best_gradient = np.array(g, dtype=float)
            self.best_told = told
        self.n_failed += bool(failed)
        if len(self.journal) == 1 and self.n_before == 0:
            self.initial = None if failed else float(f)
        n = self.n_before + len(self.journal)
        # (counted from the segment's start at the latest: a restarted segment's first point
        # is the best design again, which does not improve on itself)
        since = n - 1 - max(self.best[2], self.n_before) if self.best is not None else 0
        self.stopped = bool(stall and since >= stall and self.restarts_left > 0)
        # a stalled segment is stopped (ForcedStop) after this answer, to restart from its best
        self._tell.put(None if self.stopped else told)

    def stop(self, timeout=10.0):
        """End the nlopt thread (a callback waiting for an answer gets None: ForcedStop)."""
        if self._thread is None:
            return
        deadline = time.monotonic() + timeout
        while self._thread.is_alive() and time.monotonic() < deadline:
            try:
                self._tell.put_nowait(None)
            except queue.Full:          # an answer not taken yet: the thread goes on
                pass
            try:
                self._ask.get(timeout=0.05)     # a new request, or the thread's "done"
            except queue.Empty:
                pass
        self._thread.join(timeout=max(deadline - time.monotonic(), 0.0))
        self._thread = None


class GradientDescent(Algorithm):
    """Local gradient-based optimisation from one or more starts (module docstring).

    Parameters
    ----------
    method : {"mma", "ccsaq", "slsqp"}
        nlopt's LD_MMA, LD_CCSAQ (Svanberg's conservative methods) or LD_SLSQP.
    starts : array_like or None
        Initial designs, shape (k, n_var) (each moved onto box, curvature and volume by the
        repair first); None: ``n_starts`` A.1 designs drawn with the run's generator.
    n_starts : int
        Starts drawn when ``starts`` is None.
    max_evaluations : int
        Value-and-gradient evaluations per start (nlopt's maxeval).
    xtol_rel, ftol_rel : float
        nlopt's relative tolerances on the (scaled) design and on the cost.
    failed_value : float
        Told to nlopt for a design that did not detach.
    active_tol : float
        A constraint (normalised, G <= 0) or bound (scaled variable) within this of its limit
        counts as active in the KKT report.
    restarts : int
        When a start's nlopt ends before the budget (e.g. SLSQP's line search fails) having
        improved, a fresh nlopt continues from its best design, at most this many times.
    stall : int
        With restarts left, a segment whose best has not improved for this many evaluations is
        stopped (and restarted from its best); 0: never.
    project_starts : bool
        A start that breaks volume or curvature is moved to the nearest design that keeps them
        (:func:`project_onto_constraints`, no peel) instead of the repair's shrink: a design
        carried over from a coarser mesh keeps its Psi (the 202-variable optimum on the
        402-variable mesh: 1.8063 projected, 1.8183 repaired, 1.8060 before).
    constraint_margin : float
        nlopt sees the normalised constraints as ``G + margin <= 0``: a method whose iterates
        overshoot a nonlinear constraint slightly (SLSQP and the bilinear volume) still gives
        designs the problem accepts (its own slack is 1e-9 relative).
    bound_humps : int
        0: nlopt minimises Psi. k >= 1 (a :class:`~peelshape.problems.peel.WeightedPeelProblem`):
        the bound formulation of the maximum in Psi = c_p / ext + Pi_int^max / ref + c_c / c:
        an extra variable t (last, in [0, max(10, 4 t_0)], starting on the start's highest
        hump) replaces the normalised Pi_int^max, and the k highest humps of Pi_int(u) (the
        located local maxima, with their gradients; the problem's ``humps``) are constraints
        ``hump_j <= t``. Where several humps are nearly equal (an optimum of the min-max
        levels them) Psi has a kink that one gradient does not describe, and SLSQP stalls on
        it; with the bound, the kink is a set of smooth active constraints. Costs and bests
        are still the problem's Psi. The journal holds k gradients per evaluation. Constraint
        j is the j-th highest hump at each point (not a hump followed along the path): where
        two humps swap their order, the slots swap their functions. nlopt's evaluations
        count ``max_evaluations``; a point it asks again at once (objective and constraints,
        or a repeat) is answered without a peel, so a start may end with fewer peels.
    """

    #: The problem must not repair (gradients are not defined through the repair).
    problem_repairs = False
    #: (a checkpoint written before the option existed resumes without it)
    bound_humps = 0

    def __init__(self, method="mma", starts=None, n_starts=1, max_evaluations=200,
                 xtol_rel=1e-6, ftol_rel=1e-9, failed_value=1e3, active_tol=1e-6,
                 constraint_margin=1e-6, restarts=0, stall=0, project_starts=False,
                 bound_humps=0, output=None, **kwargs):
        if method not in METHODS:
            raise ValueError(f"method must be one of {sorted(METHODS)}, got {method!r}")
        self.method = method
        labels = getattr(starts, "labels", ())
        self.starts = None if starts is None else np.atleast_2d(np.asarray(starts, float))
        self.start_labels = tuple(labels) if self.starts is not None and len(labels) == len(
            self.starts) else None
        self.n_starts = check_number("n_starts", n_starts, low=1, integer=True)
        self.max_evaluations = check_number("max_evaluations", max_evaluations, low=1,
                                            integer=True)
        self.xtol_rel = check_number("xtol_rel", xtol_rel, low=0.0)
        self.ftol_rel = check_number("ftol_rel", ftol_rel, low=0.0)
        self.failed_value = check_number("failed_value", failed_value)
        self.active_tol = check_number("active_tol", active_tol, low=0.0)
        self.constraint_margin = check_number("constraint_margin", constraint_margin, low=0.0)
        self.restarts = check_number("restarts", restarts, low=0, integer=True)
        self.stall = check_number("stall", stall, low=0, integer=True)
        if not isinstance(project_starts, bool):
            raise ValueError(f"project_starts must be true or false, got {project_starts!r}")
        self.project_starts = project_starts
        self.bound_humps = check_number("bound_humps", bound_humps, low=0, integer=True)
        # it ends when every start's nlopt has ended (pymoo's default would stop on a
        # stalled best cost); a study's generations still bound it
        kwargs.setdefault("termination", NoTermination())
        super().__init__(output=SingleObjectiveOutput() if output is None else output,
                         **kwargs)
        self.runs = []
        self.n_gradient_evaluations = 0

    def __repr__(self):
        k = self.n_starts if self.starts is None else len(self.starts)
        return f"GradientDescent(method={self.method!r}, starts={k}, " \
               f"max_evaluations={self.max_evaluations})"

    # ---- set-up ---------------------------------------------------------------------------

    def _setup(self, problem, **kwargs):
        if problem.n_obj != 1:
            raise ValueError(f"{self.method} is single-objective, the problem has "
                             f"n_obj={problem.n_obj}")
        if getattr(problem, "repair", False):
            raise ValueError("the gradient methods need a problem with repair=False "
                             "(gradients are not defined through the repair)")
        self.space = getattr(problem, "design_space", None)
        if self.space is None:
            raise ValueError("the gradient methods need a peel problem (design_space)")
        _nlopt()
        self._xl = np.asarray(problem.xl, dtype=float).copy()
        self._xu = np.asarray(problem.xu, dtype=float).copy()
        if self.starts is not None and self.starts.shape[1] != problem.n_var:
            raise ValueError(f"starts must have {problem.n_var} columns (the genome), got "
                             f"shape {self.starts.shape}")
        values = ["F", "G", "H", "dF"]
        if self.bound_humps:
            from peelshape.problems.peel import RobustPeelProblem, WeightedPeelProblem

            if not isinstance(problem, WeightedPeelProblem) or isinstance(problem,
                                                                          RobustPeelProblem):
                raise ValueError(f"bound_humps = {self.bound_humps} needs the weighted peel "
                                 f"problem (Psi with Pi_int^max), got {type(problem).__name__}")
            values += ["int_norm", "humps", "d_humps"]
        self.evaluator = _TrialEvaluator(humps=self.bound_humps, evaluate_values_of=values)

    def _to_x(self, z):
        return self._xl + np.asarray(z, dtype=float) * (self._xu - self._xl)

    def _to_z(self, x):
        return np.clip((np.asarray(x, dtype=float) - self._xl) / (self._xu - self._xl), 0, 1)

    def _config(self):
        space, span = self.space, self._xu - self._xl

        margin = self.constraint_margin

        def constraints(result, z, grad):
            x = self._to_x(z)
            result[:] = space.constraint_values_pairs(x) + margin
            if grad.size:
                grad[:] = space.constraint_jacobian_pairs(x) * span

        return {"method": self.method, "constraints": constraints,
                "n_constr": self.space.n_constr_pairs, "max_evaluations": self.max_evaluations,
                "xtol_rel": self.xtol_rel, "ftol_rel": self.ftol_rel,
                "bound_humps": self.bound_humps}

    # ---- pymoo hooks ------------------------------------------------------------------------

    def _initialize_infill(self):
        from peelshape.operators.kernels import repair_designs

        if self.starts is None:
            from peelshape.operators.pymoo_ops import PaperSampling

            X0 = PaperSampling().do(self.problem, self.n_starts, algorithm=self,
                                    random_state=self.random_state).get("X")
        else:
            X0 = self.starts
        X0 = np.asarray(X0, dtype=float)
        X = repair_designs(self.space, X0).X
        if self.project_starts:
            for k in np.flatnonzero(~self.space.is_feasible(X0)):
                Xp = project_onto_constraints(self.space, X0[k], self.constraint_margin)
                if Xp is not None:
                    X[k] = Xp
        self.runs = [_Start(k, X0[k], self._to_z(X[k]), self.restarts) for k in range(len(X))]
        return self._collect()

    def _collect(self):
        cfg = self._config()
        Z, owners = [], []
        for run in self.runs:
            z = run.pending if (run.pending is not None and run._thread is not None) \
                else run.request(cfg)
            if z is not None:
                Z.append(z)
                owners.append(run.index)
        self._owners = owners
        if not Z:
            return None
        return Population.new(X=self._to_x(np.array(Z)))

    def _initialize_advance(self, infills=None, **kwargs):
        self._advance(infills)

    def _infill(self):
        pop = self._collect()
        if pop is None:              # every start has ended
            self.termination.terminate()
            return Population.empty()
        return pop

    def _advance(self, infills=None, **kwargs):
        if infills is None or not len(infills):
            return
        from peelshape.problems.peel import GRAD_EXACT

        F = np.asarray(infills.get("F"), dtype=float)[:, 0]
        dF = np.asarray(infills.get("dF"), dtype=float)[:, 0, :]
        CV = np.asarray(infills.get("CV"), dtype=float).reshape(-1)
        gs = np.asarray(infills.get("grad_status")).reshape(-1)
        span = self._xu - self._xl
        self.n_gradient_evaluations += len(infills)
        k_b = self.bound_humps
        if k_b:
            I = np.asarray(infills.get("int_norm"), dtype=float).reshape(-1)
            Hv = np.asarray(infills.get("humps"), dtype=float).reshape(len(F), k_b)
            dH = np.asarray(infills.get("d_humps"), dtype=float).reshape(len(F), k_b, -1)
        for j, k in enumerate(self._owners):
            if gs[j] == GRAD_EXACT and np.isfinite(F[j]):
                told = None
                if k_b:
                    # Psi less its Pi_int^max term (the first hump's gradient is that term's)
                    told = (F[j] - I[j], (dF[j] - dH[j, 0]) * span, Hv[j], dH[j] * span)
                # a best design must also keep the geometry (CV: the geometric columns)
                self.runs[k].answer(F[j], dF[j] * span, feasible=bool(CV[j] <= 0),
                                    stall=self.stall, told=told)
            else:
                told = None if not k_b else (
                    self.failed_value, np.zeros(len(span)), np.full(k_b, -1.0),
                    np.zeros((k_b, len(span))))
                self.runs[k].answer(self.failed_value, np.zeros(len(span)), feasible=False,
                                    failed=True, stall=self.stall, told=told)
        self.pop = infills if self.pop is None or not len(self.pop) else \
            Population.merge(self.pop, infills)
        # ask now (the points stay pending), so that the run ends with its last evaluation
        if self._collect() is None:
            self.termination.terminate()

    def _set_optimum(self):
        pool = self.pop if self.opt is None else Population.merge(self.opt, self.pop)
        self.opt = filter_optimum(pool, least_infeasible=True)

    def _finalize(self):
        for run in self.runs:
            run.stop()

    # ---- the report ---------------------------------------------------------------------------

    def kkt_report(self):
        """Per start: initial and best cost, evaluations, nlopt's outcome and the KKT check of
        the best design (:func:`kkt_check`); a list of dicts."""
        out = []
        for run in self.runs:
            label = (self.start_labels[run.index] if self.start_labels
                     else ("A.1 design" if self.starts is None else "given"))
            row = {"start": run.index, "label": label,
                   "evaluations": run.n_before + len(run.journal),
                   "failed_evaluations": run.n_failed,
                   "outcome": None if run.outcome is None else run.outcome["result"],
                   "restarts": len(run.outcomes), "earlier_outcomes": list(run.outcomes),
                   "initial_cost": run.initial,
                   "best_cost": None if run.best is None else run.best[0],
                   "best_evaluation": None if run.best is None else run.best[2] + 1}
            if run.best is not None:
                f, z, i, _ = run.best
                grad, humps = run.best_gradient, None
                if self.bound_humps:
                    grad, humps = run.best_told[1], run.best_told[2:]
                row["kkt"] = kkt_check(self.space, self._to_x(z), grad,
                                       self._xu - self._xl, self.active_tol,
                                       self.constraint_margin, humps)
            out.append(row)
        return out

    @property
    def best_x(self):
        """The best design over all starts (genome), or None."""
        best = [r.best for r in self.runs if r.best is not None]
        if not best:
            return None
        return self._to_x(min(best, key=lambda b: b[0])[1])


def project_onto_constraints(space, x, margin=1e-6, max_iter=100):
    """The design nearest ``x`` (in the box-scaled variables) that keeps box, curvature
    (linear pairs) and volume, by SLSQP on that purely geometric problem (no peel); None if
    it ends infeasible (the caller keeps the repair's design)."""
    from scipy.optimize import minimize as sp_minimize

    span = space.xu - space.xl
    x0 = np.clip(np.asarray(x, dtype=float), space.xl, space.xu)
    cons = {"type": "ineq", "fun": lambda y: -(space.constraint_values_pairs(y) + margin),
            "jac": lambda y: -space.constraint_jacobian_pairs(y)}
    res = sp_minimize(lambda y: float(np.sum(((y - x0) / span) ** 2)), x0,
                      jac=lambda y: 2.0 * (y - x0) / span**2, method="SLSQP",
                      bounds=list(zip(space.xl, space.xu)), constraints=[cons],
                      options={"maxiter": max_iter, "ftol": 1e-14})
    y = np.clip(res.x, space.xl, space.xu)
    return y if space.is_feasible(y) else None


def kkt_check(space, x, grad_z, span, active_tol=1e-6, margin=0.0, humps=None,
              hump_tol=HUMP_ACTIVE):
    """First-order optimality of design ``x`` in the scaled variables.

    Parameters
    ----------
    space : DesignSpace
    x : ndarray (n_var,)
    grad_z : ndarray (n_var,)
        Gradient of the cost w.r.t. the scaled variables ``z = (x - xl) / span``.
    span : ndarray (n_var,)
        ``xu - xl``.
    active_tol : float
    margin : float
        The algorithm's constraint margin (a constraint at ``-margin`` is active).
    humps : (ndarray (k,), ndarray (k, n_var)) or None
        The bound formulation (:class:`GradientDescent` ``bound_humps``): the humps of the
        normalised Pi_int(u) and their gradients in the scaled variables; ``grad_z`` is then
        the gradient of the cost without its Pi_int^max term. The humps within ``hump_tol``
        of the highest are active, with multipliers ``mu >= 0`` summing to 1 (the condition
        on t): ``grad f + sum mu_j grad hump_j + J_A^T lambda = 0``, ``1 - sum mu_j = 0``.
    hump_tol : float

    Returns
    -------
    dict
        ``grad_norm`` (|grad f|; with ``humps``, of f plus the highest hump), ``residual_norm``
        (|grad f + J_A^T lambda|, the projected gradient; with ``humps`` the t row too),
        ``relative_residual`` (their ratio), the active counts (``volume``, ``curvature_H``,
        ``curvature_W``, ``lower_bounds``, ``upper_bounds``; with ``humps`` also ``humps``),
        the volume multiplier, the largest curvature multiplier and the multipliers' sum
        (of the geometric ones).
    """
    from scipy.optimize import nnls

    G = space.constraint_values_pairs(x)
    J = space.constraint_jacobian_pairs(x) * span
    z = (x - space.xl) / span
    act = np.flatnonzero(G >= -active_tol - margin)
    lower = np.flatnonzero(z <= active_tol)
    upper = np.flatnonzero(z >= 1 - active_tol)
    n = len(x)
    cols = [J[act].T]
    if len(lower):
        cols.append(-np.eye(n)[:, lower])     # -z <= 0
    if len(upper):
        cols.append(np.eye(n)[:, upper])      # z - 1 <= 0
    A = np.concatenate(cols, axis=1) if cols else np.zeros((n, 0))
    g = np.asarray(grad_z, dtype=float)
    n_geo = A.shape[1]
    n_humps = 0
    if humps is not None:
        h, dh = np.asarray(humps[0], float), np.asarray(humps[1], float)
        on = np.flatnonzero(h >= np.max(h) - hump_tol)
        n_humps = len(on)
        # unknowns (lambda, mu); rows: the design variables, then t
        A = np.concatenate([np.concatenate([A, np.zeros((1, n_geo))]),
                            np.concatenate([dh[on].T, np.ones((1, n_humps))])], axis=1)
        b = np.concatenate([-g, [1.0]])
        gn = float(np.linalg.norm(g + dh[int(np.argmax(h))]))
    else:
        b = -g
        gn = float(np.linalg.norm(g))
    if A.shape[1]:
        lam, res = nnls(A, b, maxiter=50 * max(A.shape))
    else:
        lam, res = np.zeros(0), float(np.linalg.norm(b))
    m = space.n_nodes - 2                      # curvature pairs per curve and sign
    kind = np.where(act == 0, "volume", np.where(act <= 2 * m, "curvature_H", "curvature_W"))
    lam_c = lam[:len(act)]
    active = {"volume": int(np.sum(kind == "volume")),
              "curvature_H": int(np.sum(kind == "curvature_H")),
              "curvature_W": int(np.sum(kind == "curvature_W")),
              "lower_bounds": int(len(lower)), "upper_bounds": int(len(upper))}
    if humps is not None:
        active["humps"] = n_humps
    return {"grad_norm": gn, "residual_norm": float(res),
            "relative_residual": float(res / gn) if gn > 0 else 0.0,
            "active": active,
            "volume_multiplier": float(lam_c[kind == "volume"].sum()),
            "max_curvature_multiplier": float(lam_c[kind != "volume"].max())
            if np.any(kind != "volume") else 0.0,
            "multiplier_sum": float(lam[:n_geo].sum())}


# ---------------------------------------------------------------------------------------------
# starts from a study file
# ---------------------------------------------------------------------------------------------


def _start_error(i, entry, why):
    return ValueError(f"starts[{i}] = {entry!r}: {why}; allowed: a design CSV path (columns S, "
                      "H, W[, E]), a genome [H_1..H_n, W_1..W_n[, E_1..E_n]], {uniform: [H, W"
                      "[, E]]}, {benchmark: "
                      "[H family, W family]}, {benchmark: all} (families I..V) or, in a "
                      "family, {member: NAME}")


def _onto(nodes, S, F):
    """Nodal values ``F`` at ``S`` carried onto ``nodes``: the values themselves on the same
    nodes, else a cubic spline through them (a piecewise-linear interpolation would double the
    second differences at the old nodes on a mesh twice as fine, breaking the curvature bounds
    an optimum sits on)."""
    if len(S) == len(nodes) and np.allclose(S, nodes, rtol=0, atol=1e-9 * max(abs(S[-1]), 1)):
        return np.asarray(F, dtype=float).copy()
    from scipy.interpolate import CubicSpline

    if len(S) < 4:
        return np.interp(nodes, S, F)
    return CubicSpline(S, F)(nodes)


class StartDesigns(np.ndarray):
    """The genomes of :func:`resolve_starts` (an ndarray) with their ``labels``."""

    def __new__(cls, X, labels):
        obj = np.asarray(X, dtype=float).view(cls)
        obj.labels = tuple(labels)
        return obj

    def __array_finalize__(self, obj):
        self.labels = getattr(obj, "labels", ())


def resolve_starts(entries, space=None):
    """Initial designs from a study's ``starts`` option, shape (k, n_var).

    Entries: a path to a design CSV (``best_design.csv``: columns S, H, W and, of a graded
    strip, E; on another design mesh carried over by a cubic spline through its nodal values,
    so a design of another mesh is a start too); a genome (``n_var`` numbers);
    ``{"member": NAME}`` (in a family study: the best design of an earlier member, which the
    family kind resolves); ``{"uniform": [H, W]}`` or ``[H, W, E]``; ``{"benchmark": [h, w]}``
    (docs/model.md §3, on this design mesh, volume 7.5e5 as in the paper);
    ``{"benchmark": "all"}`` (the 25 shapes). In a design space with a modulus curve a start
    without one gets E = 1 (the material's modulus); a start with one is refused by a space
    without. Each start is moved onto box, curvature and volume by the algorithm (the repair)
    before it runs.

    With ``space`` None only the entries' form is checked (a config's dry build); returns None.

    Returns
    -------
    StartDesigns or None
        Shape (k, n_var), with ``labels`` naming each start (for the reports).
    """
    from pathlib import Path

    from peelshape.geometry import BENCHMARK_FAMILIES, benchmark_shape
    from peelshape.studies.single import read_design_csv

    if entries is None:
        return None
    if not isinstance(entries, (list, tuple)) or not entries:
        raise ValueError(f"starts must be a non-empty list or null, got {entries!r}")
    rows, names = [], []
    for i, entry in enumerate(entries):
        if isinstance(entry, str):
            path = Path(entry)
            if not path.is_file():
                raise _start_error(i, entry, "no such file")
            if space is None:
                continue
            try:
                S, H, W, E = read_design_csv(path)
            except ValueError as exc:
                raise _start_error(i, entry, f"not a design CSV ({exc})") from None
            if E is not None and not space.graded:
                raise _start_error(i, entry, "the design has a modulus column E, but the "
                                             "design space none (problem.E_min, E_max, "
                                             "E_curv_max)")
            rows.append(space.join(_onto(space.nodes, S, H), _onto(space.nodes, S, W),
                                   None if E is None else _onto(space.nodes, S, E)))
            names.append(str(entry))
        elif isinstance(entry, (list, tuple, np.ndarray)) and np.ndim(entry) == 1:
            g = np.asarray(entry, dtype=float) if all(
                isinstance(v, numbers.Real) and not isinstance(v, bool) for v in entry) else None
            if g is None or not np.all(np.isfinite(g)):
                raise _start_error(i, entry, "a genome needs finite numbers")
            if space is not None:
                if g.size != space.n_var:
                    names_ = ", ".join(f"{F}_1..{F}_n" for F in space.curve_names)
                    raise _start_error(i, "[...]", f"a genome needs {space.n_var} values "
                                                   f"({names_}), got {g.size}")
                rows.append(g)
                names.append(f"genome {i}")
        elif isinstance(entry, dict) and len(entry) == 1 and "member" in entry:
            # a family's earlier member: the family kind puts its best_design.csv here
            if not isinstance(entry["member"], str):
                raise _start_error(i, entry, "member needs the name of an earlier member")
            if space is not None:
                raise _start_error(i, entry, "a member's design is a start only inside a "
                                             "family study (which resolves it)")
        elif isinstance(entry, dict) and len(entry) == 1 and "uniform" in entry:
            v = entry["uniform"]
            if not (isinstance(v, (list, tuple)) and len(v) in (2, 3)
                    and all(isinstance(a, numbers.Real) and not isinstance(a, bool)
                            and math.isfinite(a) and a > 0 for a in v)):
                raise _start_error(i, entry, "uniform needs two or three positive numbers "
                                             "[H, W] or [H, W, E]")
            if space is not None:
                if len(v) == 3 and not space.graded:
                    raise _start_error(i, entry, "uniform [H, W, E] needs a design space with "
                                                 "a modulus curve")
                full = [np.full(space.n_nodes, float(a)) for a in v]
                rows.append(space.join(*full))
                names.append(f"uniform H {v[0]:g}, W {v[1]:g}"
                             + (f", E {v[2]:g}" if len(v) == 3 else ""))
        elif isinstance(entry, dict) and len(entry) == 1 and "benchmark" in entry:
            v = entry["benchmark"]
            if v == "all":
                pairs = [(h, w) for h in BENCHMARK_FAMILIES for w in BENCHMARK_FAMILIES]
            elif (isinstance(v, (list, tuple)) and len(v) == 2
                  and all(f in BENCHMARK_FAMILIES for f in v)):
                pairs = [tuple(v)]
            else:
                raise _start_error(i, entry, "benchmark needs [H family, W family] or all")
            if space is not None:
                for h, w in pairs:
                    _, H, W, _ = benchmark_shape(h, w, n_el_design=space.n_el_opt,
                                                 length=space.length)
                    rows.append(space.join(H, W))
                    names.append(f"benchmark ({h}, {w})")
        else:
            raise _start_error(i, entry, "not a start")
    return None if space is None else StartDesigns(np.array(rows), tuple(names))


# ---------------------------------------------------------------------------------------------
# the hybrid: exploration, then a gradient polish of the best designs
# ---------------------------------------------------------------------------------------------


class Hybrid(Algorithm):
    """A global search for ``explore_generations`` generations, then :class:`GradientDescent`
    from its ``n_polish`` best distinct feasible designs (one start each, run together).

    Both stages are attributes of this algorithm and pickle with it, so a checkpointed run
    resumes exactly in either stage. One generation of this algorithm is one generation of the
    stage that runs.

    Parameters
    ----------
    explore : str
        A registry algorithm that keeps the geometry itself (``paper_ga``, ``ga``, ``de``,
        ``pso``: not ``cmaes``, whose problem must repair).
    explore_generations : int
        Its generations after the initial population.
    explore_options : dict or None
        Its options (registry names).
    method, max_evaluations, xtol_rel, ftol_rel, failed_value, restarts, stall, bound_humps :
        Of the polish (:class:`GradientDescent`).
    n_polish : int
        Starts of the polish.
    """

    problem_repairs = False

    def __init__(self, explore="paper_ga", explore_generations=100, explore_options=None,
                 method="mma", n_polish=3, max_evaluations=200, xtol_rel=1e-6, ftol_rel=1e-9,
                 failed_value=1e3, restarts=0, stall=0, bound_humps=0, output=None, **kwargs):
        from peelshape.algorithms.registry import ALGORITHMS, problem_repairs

        if explore not in ALGORITHMS or explore in ("hybrid", *METHODS):
            raise ValueError(f"explore must be a global registry algorithm, got {explore!r}")
        if problem_repairs(explore):
            raise ValueError(f"explore = {explore!r} needs a problem that repairs, the polish "
                             "one that does not: choose paper_ga, ga, de or pso")
        self.explore = explore
        self.explore_generations = check_number("explore_generations", explore_generations,
                                                low=0, integer=True)
        self.explore_options = dict(explore_options or {})
        self.n_polish = check_number("n_polish", n_polish, low=1, integer=True)
        self.polish_options = dict(method=method, max_evaluations=max_evaluations,
                                   xtol_rel=xtol_rel, ftol_rel=ftol_rel,
                                   failed_value=failed_value, restarts=restarts,
                                   stall=stall, bound_humps=bound_humps)
        GradientDescent(**self.polish_options)       # checks the options
        kwargs.setdefault("termination", NoTermination())   # it ends with its polish
        super().__init__(output=SingleObjectiveOutput() if output is None else output,
                         **kwargs)
        self.stage = "explore"
        self.inner = self.polish = None

    def __repr__(self):
        return (f"Hybrid(explore={self.explore!r}, explore_generations="
                f"{self.explore_generations}, n_polish={self.n_polish}, "
                f"polish={self.polish_options['method']!r})")

    def _setup(self, problem, **kwargs):
        from peelshape.algorithms.registry import generations_termination, make_algorithm

        if getattr(problem, "repair", False):
            raise ValueError("the hybrid needs a problem with repair=False")
        self.inner = make_algorithm(self.explore, problem, dict(self.explore_options))
        self.inner.setup(problem, termination=generations_termination(self.explore_generations),
                         seed=self.seed)
        self.evaluator.n_eval = 0

    def next(self):
        if self.start_time is None:
            self.start_time = time.time()
        if self.stage == "explore":
            self.inner.next()
            self.off, self.pop = self.inner.off, self.inner.pop
            if not self.inner.has_next():
                self._start_polish()
        else:
            self.polish.next()
            self.off, self.pop = self.polish.off, self.polish.pop
            if not self.polish.has_next():
                self.termination.terminate()
        self.evaluator.n_eval = self.inner.evaluator.n_eval + (
            0 if self.polish is None else self.polish.evaluator.n_eval)
        # pymoo's count: the termination sees this generation's number, then it moves on
        self.n_iter = 1 if self.n_iter is None else self.n_iter
        self.is_initialized = True
        self._set_optimum()
        self.termination.update(self)
        if self.termination.has_terminated():
            self._finalize()
        self.n_iter += 1

    def _start_polish(self):
        pool = self.inner.pop if self.inner.opt is None else Population.merge(self.inner.opt,
                                                                               self.inner.pop)
        X = np.asarray(pool.get("X"), dtype=float)
        F = np.asarray(pool.get("F"), dtype=float)[:, 0]
        CV = np.asarray(pool.get("CV"), dtype=float).reshape(-1)
        starts, picked = [], []
        for i in np.argsort(F):
            if CV[i] > 0 or not np.isfinite(F[i]):
                continue
            if any(np.array_equal(X[i], s) for s in starts):
                continue
            starts.append(X[i])
            picked.append(i)
            if len(starts) == self.n_polish:
                break
        if not starts:
            raise RuntimeError("the exploration found no feasible design to polish")
        from pymoo.termination.max_gen import MaximumGenerationTermination

        names = [f"explored design {k + 1} (Psi {F[i]:.4f})" for k, i in enumerate(picked)]
        self.polish = GradientDescent(starts=StartDesigns(np.array(starts), names),
                                      **self.polish_options)
        self.polish.setup(self.problem, seed=self.seed, termination=MaximumGenerationTermination(
            self.polish_options["max_evaluations"] + 2))
        self.stage = "polish"

    def _set_optimum(self):
        pool = self.pop if self.opt is None else Population.merge(self.opt, self.pop)
        self.opt = filter_optimum(pool, least_infeasible=True)

    def _finalize(self):
        if self.polish is not None:
            self.polish._finalize()

    def repair_counts(self, off, totals):
        from peelshape.algorithms.registry import repair_counts

        if self.stage == "explore" or self.polish is None:
            return repair_counts(self.inner, off, totals)
        return 0, 0, totals

    @property
    def n_gradient_evaluations(self):
        return 0 if self.polish is None else self.polish.n_gradient_evaluations

    def kkt_report(self):
        return [] if self.polish is None else self.polish.kkt_report()
