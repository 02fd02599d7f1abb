"""``simulate(setup) -> PeelResult``: one peel of a strip to full detachment.

The setup is a frozen dataclass of four parts (strip geometry, material, adhesion, solver
options), every field nondimensional (L0 = 1 nm, E = 2 GPa; see :mod:`peelshape.units`).
:meth:`PeelSetup.from_dict` is the boundary that also accepts quantities with units.

File columns (``benchmark.csv`` and study outputs) map to result attributes as
:data:`COLUMNS` says.
"""

from __future__ import annotations

import math
import numbers
import os
import time
import warnings
from dataclasses import dataclass, field, fields, replace
from typing import Callable

import numpy as np

from . import units
from .fem.model import REFERENCE_SECTIONS, StripModel
from .geometry import check_section
from .physics import adhesion as vdw
from .physics.adhesion import CONTACT_FORCES, SECTION_LAWS, STICTION_POINTS, TANGENTIAL_LAWS
from .solve.driver import END_ROTATIONS, MAX_EXTRAPOLATION, PREDICTORS, run_peel

#: File column -> PeelResult attribute (all energies in E L0^3, forces in E L0^2).
COLUMNS = {
    "Pi_ext": "external_work",
    "Pi_int_max": "max_internal_energy",
    "Pi_c": "contact_energy",
    "u_inf": "u_detach",
    "P_max": "max_peel_force",
    "status": "status",
}


def _one_of(name, value, allowed):
    if value not in allowed:
        raise ValueError(f"{name} must be one of {allowed}, got {value!r}")


def _is_real(value):
    return isinstance(value, numbers.Real) and not isinstance(value, bool)


def _finite_positive(name, value):
    if not (isinstance(value, (int, float, np.floating, np.integer))
            and not isinstance(value, bool) and math.isfinite(value) and value > 0):
        raise ValueError(f"{name} must be a finite number > 0, got {value!r}")


# ---------------------------------------------------------------------------------------
# Setup

#: Longest FE element (L0) a setup accepts: at 5 L0 the reference strip's energies are off by
#: 2-4 % against 800 elements, at 10 L0 by 34-42 % (the peel front is not resolved).
MAX_ELEMENT_LENGTH = 5.0
#: Meshes finer than this get a :class:`PeelWarning` about the time per peel.
LARGE_MESH = 5000
#: Shortest FE element (L0) a setup accepts: the energies converge at second order in the
#: element length (0.5 % at 2.5 L0), so below 1e-3 L0 (a thousandth of a nanometre, 1/400 of
#: the van der Waals range r0) a finer mesh changes nothing above the Newton tolerance.
MIN_ELEMENT_LENGTH = 1e-3
#: Peak memory of one peel per FE element (bytes): 1.6 KB measured at 1e5 elements
#: (benchmarks/peel_memory.py), rounded up; the design sensitivities keep every state besides.
PEEL_BYTES_PER_ELEMENT = 1700
#: Time of one peel per FE element on one core (s): 50-60 us measured on the reference strip
#: from 200 to 20000 elements (benchmarks/peel_memory.py); designs that fold take longer.
PEEL_SECONDS_PER_ELEMENT = 5e-5
#: Share of the machine's memory the peels running at the same time may take.
MEMORY_SHARE = 0.5


def machine_memory():
    """Physical memory of this machine in bytes (None where the OS does not tell)."""
    try:
        return os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")
    except (AttributeError, ValueError, OSError):
        return None


def max_elements(length, concurrent=1):
    """The most FE elements a peel of a strip of ``length`` may have when ``concurrent`` peels
    run at once, and why: ``(n, reason)``. Elements no shorter than
    :data:`MIN_ELEMENT_LENGTH`, and the peels' memory (:data:`PEEL_BYTES_PER_ELEMENT`) within
    :data:`MEMORY_SHARE` of this machine's memory."""
    n_len = int(length / MIN_ELEMENT_LENGTH)
    mem = machine_memory()
    if mem is None:
        return n_len, f"elements no shorter than {MIN_ELEMENT_LENGTH:g} L0"
    n_mem = int(MEMORY_SHARE * mem / (concurrent * PEEL_BYTES_PER_ELEMENT))
    if n_mem < n_len:
        return n_mem, (f"{concurrent} peel(s) at once of {PEEL_BYTES_PER_ELEMENT / 1e3:g} KB "
                       f"per element within {100 * MEMORY_SHARE:g} % of this machine's "
                       f"{mem / 2**30:.0f} GiB")
    return n_len, (f"elements no shorter than {MIN_ELEMENT_LENGTH:g} L0: finer changes "
                   f"nothing above the solver's tolerance")


def mesh_cost(n_elements):
    """``"at least X s and about Y MB per peel"`` for a mesh of ``n_elements`` (the estimates
    above; X is the reference strip's time, designs that fold take longer)."""
    t = PEEL_SECONDS_PER_ELEMENT * n_elements
    m = PEEL_BYTES_PER_ELEMENT * n_elements
    size = f"{m / 1e9:.2g} GB" if m >= 1e9 else f"{m / 1e6:.3g} MB"
    return f"at least {t:.2g} s and about {size} per peel on one core"


class PeelWarning(UserWarning):
    """A setting the simulator accepts but that a user should know the cost of."""


@dataclass(frozen=True, eq=False)
class Strip:
    """Strip geometry: length, section height H(S), width W(S) and optionally a graded
    Young's modulus E(S).

    Either nodal values on an equal-element design mesh (``height``, ``width``, ``modulus``:
    sequences of equal length n >= 2, interpolated linearly) or vectorised callables of S.

    Attributes
    ----------
    height, width : tuple of float or callable
    length : float
        ``L`` (default 200).
    modulus : tuple of float, callable or None
        ``E(S)`` relative to ``material.E`` (1.0: the material's modulus, 2 GPa by default):
        the beam's section stiffness uses ``material.E * modulus(S)`` at each element's
        quadrature point (docs/model.md §2). None (the default): uniform ``material.E``, the
        model bit for bit as without the field.
    """

    height: tuple | Callable
    width: tuple | Callable
    length: float = 200.0
    modulus: tuple | Callable | None = None

    def __post_init__(self):
        _finite_positive("strip.length", self.length)
        for name in ("height", "width", "modulus"):
            v = getattr(self, name)
            if callable(v) or (v is None and name == "modulus"):
                continue
            arr = np.asarray(v, dtype=float) if _is_numeric_seq(v) else None
            if arr is None or arr.ndim != 1 or arr.size < 2:
                raise ValueError(f"strip.{name} must be a callable of S or a 1-D sequence of "
                                 f"at least 2 nodal values, got {v!r}")
            if not np.all(np.isfinite(arr)) or np.any(arr <= 0):
                bad = arr[~(np.isfinite(arr) & (arr > 0))][0]
                raise ValueError(f"strip.{name} values must be finite and > 0, got {bad!r}")
            if name != "modulus":
                check_section(f"strip.{name}", arr, self.length, name)
            object.__setattr__(self, name, tuple(float(x) for x in arr))
        if not callable(self.height) and not callable(self.width) \
                and len(self.height) != len(self.width):
            raise ValueError(f"strip.height and strip.width must have the same number of nodal "
                             f"values, got {len(self.height)} and {len(self.width)}")
        if isinstance(self.modulus, tuple) and not callable(self.height) \
                and len(self.modulus) != len(self.height):
            raise ValueError(f"strip.modulus must have as many nodal values as strip.height, "
                             f"got {len(self.modulus)} and {len(self.height)}")

    @classmethod
    def uniform(cls, height=25.0, width=150.0, length=200.0):
        """The rectangular strip (the reference strip of docs/model.md §3 by default)."""
        return cls((height, height), (width, width), length)

    def functions(self):
        """``(H_of, W_of)``: vectorised functions of S (checked finite and > 0 when called)."""
        return self._function("height"), self._function("width")

    def modulus_function(self):
        """``E_of``, the relative modulus as a vectorised function of S, or None (uniform)."""
        return None if self.modulus is None else self._function("modulus")

    def _function(self, name):
        v = getattr(self, name)
        if callable(v):
            def f(S, _v=v, _n=name):
                out = np.broadcast_to(np.asarray(_v(S), float), np.shape(S))
                if not np.all(np.isfinite(out)) or np.any(out <= 0):
                    raise ValueError(f"strip.{_n}: the callable must give finite values > 0 "
                                     f"on [0, L]")
                return out
            return f
        nodes = np.linspace(0.0, self.length, len(v))
        vals = np.asarray(v)
        return lambda S: np.interp(S, nodes, vals)


def _is_numeric_seq(v):
    try:
        arr = np.asarray(v, dtype=float)
    except (TypeError, ValueError):
        return False
    return arr.ndim == 1


@dataclass(frozen=True)
class Material:
    """Linear elastic material (E = 1 in L0 / E units)."""

    E: float = 1.0
    nu: float = 0.2
    shear_factor: float = 5.0 / 6.0

    def __post_init__(self):
        _finite_positive("material.E", self.E)
        _finite_positive("material.shear_factor", self.shear_factor)
        if not (isinstance(self.nu, (int, float)) and -1.0 < self.nu < 0.5):
            raise ValueError(f"material.nu must be in (-1, 0.5), got {self.nu!r}")


@dataclass(frozen=True)
class Adhesion:
    """Van der Waals adhesion of the strip's tip part ``[L - contact_length, L]``.

    Attributes
    ----------
    hamaker : float
        ``A_H / (E L0^3)`` (0.05 for 1e-19 J).
    r0 : float
        Length scale of the law (0.4 nm).
    contact_length : float or None
        ``L_c``; None means ``0.5 L``.
    section_law : {"exact", "thick"}
    contact_forces : {"potential", "no_moment", "lever_arm"}
    n_gauss : int
        Quadrature points per element.
    cutoff : float or None
        Distance of a section's lowest point ``y - H/2`` from the substrate beyond which it
        does not interact; the potential fades out smoothly (C^2) from ``cutoff / 2``.
        None: every point always interacts.  Default 20 (L0): |gamma| there is 0.02 % of
        w_adh, and it moves every benchmark value by < 0.05 % (benchmarks/cutoff_effect.py).
    tangential : {"frictionless", "stiction"}
        Tangential contact (docs/model.md §9): ``frictionless`` (the paper's: the attached
        part slides freely) or ``stiction``: each adhesion point's section is tied to where it
        adhered by a tangential spring ``1/2 k_t W (x - X)^2 psi(d)`` per area that fades (C^2)
        with the lower-edge gap ``d`` over ``stiction_range``; conservative, its energy is part
        of ``Pi_adh``.
    stiction_stiffness : float or None
        ``k_t`` per unit area (E / L0); None: the normal stiffness of the van der Waals law at
        equilibrium, ``-p'(r_eq)`` (an isotropic interface; 3.78 E / L0 for the defaults).
    stiction_range : tuple of float or None
        ``(d0, d1)``: ``psi = 1`` for ``d <= d0``, 0 for ``d >= d1``; None: from the gap of the
        largest attraction ``r0 5^(-1/6)`` (where the interface starts to open) to ``r0``
        (:func:`peelshape.physics.adhesion.stiction_range`; 0.306 .. 0.4 nm).
    stiction_point : {"axis", "lower_edge"}
        What the spring ties: the section's axis position ``x`` (default) or its lower edge
        ``x + H/2 sin(theta)`` (no slip of the lower surface: it also holds the sections'
        rotation at the peel front; measured effect in docs/model.md §9).
    """

    hamaker: float = 0.05
    r0: float = 0.4
    contact_length: float | None = None
    section_law: str = "exact"
    contact_forces: str = "potential"
    n_gauss: int = 4
    cutoff: float | None = 20.0
    tangential: str = "frictionless"
    stiction_stiffness: float | None = None
    stiction_range: tuple | None = None
    stiction_point: str = "axis"

    def __post_init__(self):
        _finite_positive("adhesion.hamaker", self.hamaker)
        _finite_positive("adhesion.r0", self.r0)
        if self.contact_length is not None:
            _finite_positive("adhesion.contact_length", self.contact_length)
        _one_of("adhesion.section_law", self.section_law, SECTION_LAWS)
        _one_of("adhesion.contact_forces", self.contact_forces, CONTACT_FORCES)
        if self.cutoff is not None:
            _finite_positive("adhesion.cutoff", self.cutoff)
        if not (isinstance(self.n_gauss, int) and 1 <= self.n_gauss <= 16):
            raise ValueError(f"adhesion.n_gauss must be an integer in [1, 16], "
                             f"got {self.n_gauss!r}")
        _one_of("adhesion.tangential", self.tangential, TANGENTIAL_LAWS)
        _one_of("adhesion.stiction_point", self.stiction_point, STICTION_POINTS)
        if self.stiction_stiffness is not None:
            _finite_positive("adhesion.stiction_stiffness", self.stiction_stiffness)
        if self.stiction_range is not None:
            r = self.stiction_range
            if not (isinstance(r, (tuple, list)) and len(r) == 2 and all(_is_real(v) for v in r)
                    and 0.0 < r[0] < r[1] and math.isfinite(r[1])):
                raise ValueError(f"adhesion.stiction_range must be two numbers 0 < d0 < d1, "
                                 f"got {r!r}")
            object.__setattr__(self, "stiction_range", (float(r[0]), float(r[1])))


@dataclass(frozen=True)
class Solver:
    """FE mesh, loading and solver options (docs/model.md §2).

    ================== ============= ==================================================
    name               default       meaning
    ================== ============= ==================================================
    n_elements         200           FE elements on [0, L]
    accuracy           1e-3          the one accuracy knob (see
                                     :mod:`peelshape.solve.driver`): energy-balance
                                     defect per step <= accuracy * Pi_c, P(u) and
                                     Pi_int(u) resolved to accuracy relative, the fold
                                     (u_inf) bracketed to accuracy * max(u, 1) / 10
    du_max             5.0           cap on the load step (accuracy sets the steps)
    growth             2.0           largest step growth after an easy step
    easy_iterations    4             a step that converged in at most this many
                                     iterations may grow
    max_iterations     12            Newton iterations per step before halving it
    tolerance          4e-8          max-norm of the free residual, relative to the force
                                     scale w_adh * mean width (1e-7 E L0^2 on the
                                     reference strip)
    gap_guard          0.5           line search keeps min(r1, r2) >= gap_guard * r_eq
    u_max              300           budget: largest lift
    max_steps          20000         budget: load steps
    max_newton         100000        budget: Newton iterations in total
    detach_fraction    0.05          detached when |Pi_adh| < this * w_adh A_c
    relax_iterations   3000          relaxation iterations at a fold
    follow_final_snap  False         relax the final snap until the strip rests (else stop
                                     once the adhesion left is below detach_fraction)
    predictor          "extrapolate" start of Newton: "extrapolate" (polynomial through
                                     the last states of the branch) or "tangent" (a solve)
    extrapolation_points 5           states of the branch the extrapolation goes through
                                     (2..8)
    end_rotation       "free"        rotation of the lifted end: "free" or "clamped"
    reference_sections "vertical"    stress-free sections: "vertical" or "normal"
    peel_angle         90.0          direction of the pull in degrees from the substrate,
                                     measured from the peeled-off side (0 < angle < 180;
                                     90: vertical lift, the paper's): the end moves by
                                     u along (-cos, sin)(angle); across the pull it is
                                     free with stiction (the end force is along the
                                     pull), held with frictionless contact
                                     (docs/model.md §9)
    ================== ============= ==================================================
    """

    n_elements: int = 200
    accuracy: float = 1e-3
    du_max: float = 5.0
    growth: float = 2.0
    easy_iterations: int = 4
    max_iterations: int = 12
    tolerance: float = 4e-8
    gap_guard: float = 0.5
    u_max: float = 300.0
    max_steps: int = 20000
    max_newton: int = 100000
    detach_fraction: float = 0.05
    relax_iterations: int = 3000
    follow_final_snap: bool = False
    predictor: str = "extrapolate"
    extrapolation_points: int = 5
    end_rotation: str = "free"
    reference_sections: str = "vertical"
    peel_angle: float = 90.0

    def __post_init__(self):
        for name in ("n_elements", "easy_iterations", "max_iterations", "max_steps",
                     "max_newton", "relax_iterations"):
            v = getattr(self, name)
            if not (isinstance(v, numbers.Integral) and not isinstance(v, bool) and v >= 1):
                raise ValueError(f"solver.{name} must be an integer >= 1, got {v!r}")
            object.__setattr__(self, name, int(v))       # numpy integers as plain ints
        for name in ("du_max", "tolerance", "gap_guard", "u_max"):
            _finite_positive(f"solver.{name}", getattr(self, name))
        if not (isinstance(self.accuracy, (int, float, np.floating)) and not isinstance(
                self.accuracy, bool) and 1e-9 <= self.accuracy <= 1e-2):
            raise ValueError(f"solver.accuracy must be a number in [1e-9, 1e-2], "
                             f"got {self.accuracy!r}")
        if not (_is_real(self.growth) and self.growth >= 1.0):
            raise ValueError(f"solver.growth must be a number >= 1, got {self.growth!r}")
        if not (_is_real(self.detach_fraction) and 0.0 < self.detach_fraction < 1.0):
            raise ValueError(f"solver.detach_fraction must be a number in (0, 1), "
                             f"got {self.detach_fraction!r}")
        if not isinstance(self.follow_final_snap, (bool, np.bool_)):
            raise ValueError(f"solver.follow_final_snap must be true or false, "
                             f"got {self.follow_final_snap!r}")
        object.__setattr__(self, "follow_final_snap", bool(self.follow_final_snap))
        if not self.gap_guard < 1.0:
            raise ValueError(f"solver.gap_guard must be in (0, 1), got {self.gap_guard!r}")
        _one_of("solver.predictor", self.predictor, PREDICTORS)
        v = self.extrapolation_points
        if not (isinstance(v, int) and not isinstance(v, bool) and 2 <= v <= MAX_EXTRAPOLATION):
            raise ValueError(f"solver.extrapolation_points must be an integer in 2..."
                             f"{MAX_EXTRAPOLATION}, got {v!r}")
        _one_of("solver.end_rotation", self.end_rotation, END_ROTATIONS)
        _one_of("solver.reference_sections", self.reference_sections, REFERENCE_SECTIONS)
        if not (_is_real(self.peel_angle) and 0.0 < self.peel_angle < 180.0):
            raise ValueError(f"solver.peel_angle must be a number of degrees in (0, 180), "
                             f"got {self.peel_angle!r}")
        object.__setattr__(self, "peel_angle", float(self.peel_angle))

    @property
    def pull_direction(self):
        """Unit vector ``(a_x, a_y)`` the lifted end moves along: ``(-cos, sin)(peel_angle)``,
        exactly ``(0, 1)`` at 90 degrees."""
        if self.peel_angle == 90.0:
            return 0.0, 1.0
        t = math.radians(self.peel_angle)
        return -math.cos(t), math.sin(t)


@dataclass(frozen=True, eq=False)
class PeelSetup:
    """Everything one peel needs.

    Attributes
    ----------
    strip : Strip
    material : Material
    adhesion : Adhesion
    solver : Solver
    snapshot_u : tuple of float
        Lifts at which deformed configurations are stored (the first equilibrium at or
        beyond each).
    """

    strip: Strip
    material: Material = field(default_factory=Material)
    adhesion: Adhesion = field(default_factory=Adhesion)
    solver: Solver = field(default_factory=Solver)
    snapshot_u: tuple = ()

    def __post_init__(self):
        for name, cls in (("strip", Strip), ("material", Material), ("adhesion", Adhesion),
                          ("solver", Solver)):
            if not isinstance(getattr(self, name), cls):
                raise ValueError(f"{name} must be a {cls.__name__}, got "
                                 f"{type(getattr(self, name)).__name__}")
        Lc = self.adhesion.contact_length
        if Lc is not None and Lc > self.strip.length:
            raise ValueError(f"adhesion.contact_length must be in (0, L] = (0, "
                             f"{self.strip.length}], got {Lc!r}")
        h = self.strip.length / self.solver.n_elements
        if h > MAX_ELEMENT_LENGTH:
            raise ValueError(
                f"solver.n_elements = {self.solver.n_elements}: elements of {h:.4g} L0 (L = "
                f"{self.strip.length:g}) are longer than {MAX_ELEMENT_LENGTH:g} L0 and do not "
                f"resolve the peel front (measured on the reference strip: energies off by 2-4 % "
                f"at 5 L0, 34-42 % at 10 L0); allowed: n_elements >= "
                f"{math.ceil(self.strip.length / MAX_ELEMENT_LENGTH)}")
        n_max, why = max_elements(self.strip.length)
        if self.solver.n_elements > n_max:
            raise ValueError(
                f"solver.n_elements = {self.solver.n_elements}: more than this machine can "
                f"peel usefully ({mesh_cost(self.solver.n_elements)}); allowed: n_elements "
                f"<= {n_max} ({why})")
        if self.solver.n_elements > LARGE_MESH:
            warnings.warn(f"solver.n_elements = {self.solver.n_elements}: "
                          f"{mesh_cost(self.solver.n_elements)}", PeelWarning, stacklevel=3)
        snaps = tuple(float(s) for s in self.snapshot_u)
        if any(not math.isfinite(s) or s < 0 for s in snaps):
            raise ValueError(f"snapshot_u must be finite lifts >= 0, got {self.snapshot_u!r}")
        object.__setattr__(self, "snapshot_u", snaps)

    @property
    def contact_length(self):
        Lc = self.adhesion.contact_length
        return 0.5 * self.strip.length if Lc is None else Lc

    def with_options(self, **changes):
        """Copy with solver / adhesion fields changed by name (e.g. ``n_elements=400``)."""
        solver_names = {f.name for f in fields(Solver)}
        adh_names = {f.name for f in fields(Adhesion)}
        s, a, top = {}, {}, {}
        for k, v in changes.items():
            if k in solver_names:
                s[k] = v
            elif k in adh_names:
                a[k] = v
            elif k in ("snapshot_u", "strip", "material"):
                top[k] = v
            else:
                raise ValueError(f"unknown option {k!r}; allowed: "
                                 f"{sorted(solver_names | adh_names)}")
        solver = self.solver
        if s:
            solver = replace(Solver(**{f.name: getattr(self.solver, f.name)
                                       for f in fields(Solver)}), **s)
        return replace(self, solver=solver, adhesion=replace(self.adhesion, **a), **top)

    @classmethod
    def from_dict(cls, d):
        """Build a setup from a mapping (the config boundary: quantities with units allowed).

        Keys: ``strip`` (``height``, ``width``, ``length``), ``material`` (``E``, ``nu``,
        ``shear_factor``), ``adhesion`` (``hamaker``, ``r0``, ``contact_length``, ...),
        ``solver`` (see :class:`Solver`), ``snapshot_u``.  Lengths may be
        given as ``"200 nm"``, the Hamaker constant as ``"1e-19 J"``, E as ``"2 GPa"``
        (E other than 2 GPa rescales nothing: the model is in E units, so it must be 1).
        ``height`` and ``width`` are lists of nodal values, or one value (``25``,
        ``"25 nm"``) for a uniform strip.
        """
        if "backend" in d:
            raise ValueError(f"backend = {d['backend']!r}: the setup has no backend any more (the "
                             f"peel has one, compiled implementation); remove the key")
        allowed = {"strip", "material", "adhesion", "solver", "snapshot_u"}
        unknown = set(d) - allowed
        if unknown:
            raise ValueError(f"unknown setup key(s) {sorted(unknown)}; allowed: "
                             f"{sorted(allowed)}")
        sd = dict(d.get("strip", {}))
        bad = sorted(set(sd) - {"height", "width", "length"})
        missing = [k for k in ("height", "width") if k not in sd]
        if bad or missing:
            what = ", ".join(([f"unknown key(s) {bad}"] if bad else [])
                             + ([f"missing {missing}"] if missing else []))
            raise ValueError(f"strip: {what}; allowed: height, width (both required), length")
        L = units.nondimensional(sd.pop("length", 200.0), "length", "strip.length")

        def conv(v, n):
            # a callable of S, nodal values (numbers or quantities), or one value (a number or
            # a quantity such as "25 nm"): a uniform strip
            if callable(v):
                return v
            if isinstance(v, (str, numbers.Real)) and not isinstance(v, bool):
                x = units.nondimensional(v, "length", f"strip.{n}")
                return [x, x]
            if not isinstance(v, (list, tuple, np.ndarray)):
                raise ValueError(f"strip.{n} must be a length (e.g. 25 or \"25 nm\"), a list of "
                                 f"nodal lengths or a callable of S, got {v!r}")
            return [units.nondimensional(x, "length", f"strip.{n}[{i}]")
                    for i, x in enumerate(v)]

        strip = Strip(conv(sd.pop("height"), "height"), conv(sd.pop("width"), "width"), L)
        md = dict(d.get("material", {}))
        if "E" in md:
            E = units.nondimensional(md["E"], "stress", "material.E")
            if abs(E - 1.0) > 1e-12:
                raise ValueError(f"material.E must be 2 GPa (the unit of stress), got "
                                 f"{md['E']!r}")
            md["E"] = 1.0
        ad = dict(d.get("adhesion", {}))
        if "hamaker" in ad:
            ad["hamaker"] = units.nondimensional(ad["hamaker"], "energy", "adhesion.hamaker")
        for k in ("r0", "contact_length", "cutoff"):
            if ad.get(k) is not None:
                ad[k] = units.nondimensional(ad[k], "length", f"adhesion.{k}")
        sv = dict(d.get("solver", {}))
        for k in ("du_max", "u_max"):
            if sv.get(k) is not None:
                sv[k] = units.nondimensional(sv[k], "length", f"solver.{k}")
        for part, cls_, dd in (("material", Material, md), ("adhesion", Adhesion, ad),
                               ("solver", Solver, sv)):
            names = {f.name for f in fields(cls_)}
            bad = set(dd) - names
            if bad:
                raise ValueError(f"unknown {part} key(s) {sorted(bad)}; allowed: "
                                 f"{sorted(names)}")
        return cls(strip, Material(**md), Adhesion(**ad), Solver(**sv),
                   tuple(d.get("snapshot_u", ())))


# ---------------------------------------------------------------------------------------
# Result


@dataclass(frozen=True, eq=False)
class Snapshot:
    """A deformed configuration.

    Attributes
    ----------
    u : float
        Lift.
    axis : ndarray, shape (n_nodes, 2)
        Axis positions (x, y).
    lower_surface : ndarray, shape (n_nodes, 2)
        Lower-edge positions.
    rotation : ndarray, shape (n_nodes,)
        Section rotations theta.
    """

    u: float
    axis: np.ndarray
    lower_surface: np.ndarray
    rotation: np.ndarray

    def __repr__(self):
        return f"Snapshot(u={self.u:.4g}, {len(self.axis)} nodes)"


@dataclass(frozen=True, eq=False)
class PeelResult:
    """Outcome of one peel (L0 / E units).

    Path arrays (one entry per equilibrium state; the landed states of partial snaps
    included; the final snap's landing only with ``follow_final_snap``, and then it is the
    last entry and enters no maximum): ``u``, ``peel_force`` P(u), ``internal_energy``
    Pi_int(u), ``adhesion_energy`` Pi_adh(u), ``work`` Pi_ext(u) (the external work up to
    each state: from the state's stored energy with the potential contact forces).
    ``snaps``: ``(u, released energy)`` of each partial snap.

    Scalars: ``external_work`` Pi_ext^inf, ``max_internal_energy`` Pi_int^max,
    ``contact_energy`` Pi_c^inf = w_adh A_c, ``u_detach`` u_inf, ``max_peel_force`` P_max;
    ``status`` ("detached" or "failed") with ``reason``; counts ``n_steps``, ``n_snaps``,
    ``n_newton`` (linear solves, relaxation included), ``n_relax``, ``n_rejected`` (steps
    redone shorter for accuracy).
    """

    u: np.ndarray
    peel_force: np.ndarray
    internal_energy: np.ndarray
    adhesion_energy: np.ndarray
    work: np.ndarray
    snapshots: tuple
    snaps: tuple
    external_work: float
    max_internal_energy: float
    contact_energy: float
    u_detach: float
    max_peel_force: float
    status: str
    reason: str
    n_steps: int
    n_snaps: int
    n_newton: int
    n_relax: int
    n_rejected: int
    #: with ``simulate(setup, sensitivities=True)``: gradients of ``external_work``,
    #: ``max_internal_energy``, ``contact_energy``, ``u_detach`` and ``max_peel_force`` w.r.t.
    #: the nodal design ``(H_1..H_n, W_1..W_n)``, each shape (2n,); None otherwise and for a
    #: peel that failed; with ``humps``, also ``max_internal_energy_humps`` (values, gradients)
    sensitivities: dict | None = None
    #: with sensitivities: the approximations they hold, counted
    #: (:data:`peelshape.solve.sensitivity.APPROXIMATIONS` -> int; all 0: exact), None without
    sensitivity_approximations: dict | None = None
    #: wall time (s) of the peel (model, path; with sensitivities also keeping the states) and
    #: of forming the sensitivities (0.0 without), measured in this call
    seconds: tuple = (0.0, 0.0)

    @property
    def detached(self):
        return self.status == "detached"

    def column(self, name):
        """Value of a file column (see :data:`COLUMNS`)."""
        return getattr(self, COLUMNS[name])

    def __repr__(self):
        # the scalars and counts only: the path arrays and snapshots would run to ~55 KB
        reason = f", reason={self.reason!r}" if self.status != "detached" else ""
        return (f"PeelResult(status={self.status!r}{reason}, "
                f"external_work={self.external_work:.6g}, "
                f"max_internal_energy={self.max_internal_energy:.6g}, "
                f"contact_energy={self.contact_energy:.6g}, u_detach={self.u_detach:.6g}, "
                f"max_peel_force={self.max_peel_force:.6g}, {len(self.u)} states, "
                f"{len(self.snapshots)} snapshots, n_steps={self.n_steps}, "
                f"n_snaps={self.n_snaps}, n_newton={self.n_newton})")


# ---------------------------------------------------------------------------------------
# Simulation


def build_model(setup):
    """The FE model of a setup: mesh, reference configuration, adhesion points."""
    H_of, W_of = setup.strip.functions()
    L = setup.strip.length
    S = np.linspace(0.0, L, setup.solver.n_elements + 1)
    a, m = setup.adhesion, setup.material
    return StripModel(S, H_of, W_of, E=m.E, nu=m.nu, shear_factor=m.shear_factor,
                      E_of=setup.strip.modulus_function(),
                      hamaker=a.hamaker, r0=a.r0, contact_start=L - setup.contact_length,
                      section_law=a.section_law, contact_forces=a.contact_forces,
                      n_gauss=a.n_gauss, reference_sections=setup.solver.reference_sections,
                      cutoff=a.cutoff, tangential=a.tangential,
                      stiction_stiffness=a.stiction_stiffness, stiction_range=a.stiction_range,
                      stiction_point=a.stiction_point, pull=setup.solver.pull_direction)


def contact_energy(setup, model=None):
    """``Pi_c^inf = w_adh A_c`` with ``A_c`` the width integrated over the adhesive part.

    Uses the model's adhesion quadrature (exact for the piecewise-linear widths of design
    meshes whose nodes the FE mesh contains).
    """
    model = model or build_model(setup)
    a = setup.adhesion
    A_c = float(model.points.weight @ model.points.W)
    return vdw.work_of_adhesion(a.hamaker, a.r0) * A_c


def check_sensitivity_setup(setup):
    """Raise ValueError unless :func:`simulate` can form the design sensitivities of ``setup``
    (nodal strips on one design mesh, potential contact forces, vertical reference sections).
    """
    if callable(setup.strip.height) or callable(setup.strip.width):
        raise ValueError("sensitivities need a strip given by nodal values (height and width "
                         "sequences on the design mesh), not callables")
    if setup.adhesion.contact_forces != "potential":
        raise ValueError(f"sensitivities need adhesion.contact_forces = 'potential' (a stored "
                         f"energy), got {setup.adhesion.contact_forces!r}")
    if setup.solver.reference_sections != "vertical":
        raise ValueError("sensitivities need solver.reference_sections = 'vertical'")
    if setup.solver.peel_angle != 90.0 and setup.adhesion.tangential == "frictionless":
        raise ValueError(f"sensitivities at solver.peel_angle {setup.solver.peel_angle:g} need "
                         f"adhesion.tangential 'stiction' (frictionless contact holds the end "
                         f"across the pull: the strip slides; docs/model.md §9)")
    if len(setup.strip.height) != len(setup.strip.width):
        raise ValueError("sensitivities need height and width on the same design mesh")
    if callable(setup.strip.modulus):
        raise ValueError("sensitivities need a modulus given by nodal values (a sequence on "
                         "the design mesh) or none, not a callable")


def contact_energy_design_gradient(setup, model):
    """``dPi_c/d(H_1..H_n, W_1..W_n[, E_1..E_n])`` of :func:`contact_energy` (its quadrature,
    exact for any FE mesh), shape (n_var,): zero on H (and E), ``w_adh sum_k w_k N_i(S_k)``
    on W_i."""
    from .fem.sensitivity import design_jacobian

    H, W = np.asarray(setup.strip.height), np.asarray(setup.strip.width)
    E = None if setup.strip.modulus is None else np.asarray(setup.strip.modulus)
    jac = design_jacobian(model, H, W, E)
    n = jac.n_design
    g = np.zeros(jac.n_var)
    w = vdw.work_of_adhesion(setup.adhesion.hamaker, setup.adhesion.r0) * model.points.weight
    np.add.at(g, n + jac.point_index, (1.0 - jac.point_weight) * w)
    np.add.at(g, n + jac.point_index + 1, jac.point_weight * w)
    return g


def check_humps(humps):
    """``humps`` (of :func:`simulate` and the peel problems' evaluation) checked: an integer
    >= 0, else ValueError naming it."""
    if isinstance(humps, bool) or not isinstance(humps, numbers.Integral) or humps < 0:
        raise ValueError(f"humps must be an integer >= 0, got {humps!r}")


def warm_kernels(sensitivities=True):
    """Compile (first run) or load from the cache every numba kernel of a peel and (with
    ``sensitivities``) of its sensitivities, by peeling a small strip; returns the seconds it
    took. A process calls it before it times peels (the CLI, each pool worker): a kernel's
    first call otherwise lands in the first peel's timing (0.75 s from the cache, about a
    minute compiling; a run without gradients leaves the sensitivities' ~8 s out)."""
    t0 = time.perf_counter()
    simulate(PeelSetup(Strip.uniform(height=15.0, length=40.0),
                       solver=Solver(n_elements=8, accuracy=1e-2)),
             sensitivities=sensitivities, humps=1 if sensitivities else 0)
    return time.perf_counter() - t0


def simulate(setup, sensitivities=False, humps=0):
    """Peel the strip of ``setup`` to detachment.

    Returns a :class:`PeelResult`; a strip that cannot be peeled within the budget gets
    ``status == "failed"`` with the reason (no exception, no NaN).

    With ``sensitivities`` (strips given by nodal values, potential contact forces) the
    result's ``sensitivities`` holds the gradients of its outputs w.r.t. the nodal design
    (:mod:`peelshape.solve.sensitivity` gives the formulation); None if the peel failed, or,
    with a :class:`PeelWarning` saying why, if a fold or maximum could not be located; the
    approximations they hold are counted in ``sensitivity_approximations`` (a dropped location
    term, a lost maximum, ...: :data:`peelshape.solve.sensitivity.APPROXIMATIONS`).
    ``humps`` (with ``sensitivities``): also the ``humps`` highest local maxima of the path's
    internal energy with their gradients, ``sensitivities["max_internal_energy_humps"] =
    (values (k,), gradients (k, n_var))`` (the bound formulation of a gradient optimiser;
    :func:`peelshape.solve.sensitivity.path_sensitivities`).

    Raises
    ------
    ValueError
        Only for a setup the model cannot represent (e.g. ``|H'| >= 2``), or, with
        ``sensitivities``, one they are not defined for.
    """
    if sensitivities:
        check_sensitivity_setup(setup)
    check_humps(humps)
    if humps and not sensitivities:
        raise ValueError("humps needs sensitivities=True")
    t0 = time.perf_counter()
    model = build_model(setup)
    Pc = contact_energy(setup, model)
    rec = run_peel(model, setup.solver, Pc, setup.snapshot_u, keep_states=sensitivities)
    grads = approximations = None
    t1 = time.perf_counter()
    if sensitivities and rec.status == "detached":
        from .solve.sensitivity import APPROXIMATIONS, PathContext, path_sensitivities

        ctx = PathContext.of(model, setup.strip.height, setup.strip.width,
                             setup.solver.end_rotation, setup.solver.tolerance,
                             setup.strip.modulus)
        try:
            grads, info = path_sensitivities(ctx, rec,
                                             contact_energy_design_gradient(setup, model),
                                             setup.solver.detach_fraction, Pc, humps=humps)
            approximations = {k: int(info[k]) for k in APPROXIMATIONS}
        except (RuntimeError, NotImplementedError) as e:
            warnings.warn(f"no sensitivities for this peel: {e}", PeelWarning, stacklevel=2)
    snaps = []
    for u, q in rec.snapshots:
        q = model.physical(q)
        snaps.append(Snapshot(u, np.stack([q[0::3], q[1::3]], axis=-1),
                              model.lower_surface(q), q[2::3].copy()))
    P = np.asarray(rec.peel_force)
    ok = rec.status == "detached"
    return PeelResult(
        u=np.asarray(rec.u), peel_force=P,
        internal_energy=np.asarray(rec.internal_energy),
        adhesion_energy=np.asarray(rec.adhesion_energy), work=np.asarray(rec.work),
        snapshots=tuple(snaps), snaps=tuple(rec.snaps),
        external_work=float(rec.external_work),
        max_internal_energy=float(rec.max_internal_energy), contact_energy=float(Pc),
        u_detach=float(rec.u_detach) if ok else float(rec.u[-1] if len(rec.u) else 0.0),
        max_peel_force=float(rec.max_peel_force),
        status=rec.status, reason=rec.reason, n_steps=rec.n_steps, n_snaps=rec.n_snaps,
        n_newton=rec.n_newton, n_relax=rec.n_relax, n_rejected=rec.n_rejected,
        sensitivities=grads, sensitivity_approximations=approximations,
        seconds=(t1 - t0, time.perf_counter() - t1))
