"""The declared scenario schema: frozen value types for everything a TOML scenario can say.

Every dataclass validates and normalises its own fields in ``__post_init__`` (ints given for
floats become floats, lists become tuples, strings become enum members), so a value built from
code is checked exactly like one read from a file. A failed check raises
:class:`~emcontact.errors.ScenarioError` whose key is the field's TOML spelling relative to the
object (``poisson_ratio``, ``center[1]``, ``fixed[0]``); the loader prefixes the path of the
enclosing table (``body[0].material.poisson_ratio``).

Messages follow the form ``<what is wrong> (got <repr of value>)``.
"""

from __future__ import annotations

import difflib
import math
import numbers
import re
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from enum import StrEnum
from pathlib import Path
from types import MappingProxyType
from typing import Any, TypeVar

from emcontact.errors import ScenarioError

#: Upper limit on the number of cells of one body, and of all bodies together (a guard against
#: typos such as ``cells_around = 3200000``, and a bound on the memory that building a model
#: takes: about 1.2 GB for 200 000 hex8 cells).
MAX_CELLS_PER_BODY = 250_000

_NAME_RE = re.compile(r"[A-Za-z0-9_-]+")


# --------------------------------------------------------------------------------------------
# Enumerations (the values are the only accepted TOML spellings)
# --------------------------------------------------------------------------------------------


class IntegratorKind(StrEnum):
    """Time integration scheme."""

    ENERGY_MOMENTUM = "energy_momentum"
    MIDPOINT = "midpoint"
    NEWMARK = "newmark"
    HHT = "hht"
    STATIC = "static"


class MassKind(StrEnum):
    """Mass matrix flavour."""

    CONSISTENT = "consistent"
    LUMPED = "lumped"


class MaterialModel(StrEnum):
    """Hyperelastic material law."""

    SAINT_VENANT_KIRCHHOFF = "saint_venant_kirchhoff"
    NEO_HOOKEAN = "neo_hookean"


class MeshGenerator(StrEnum):
    """Where a body's mesh comes from."""

    RING = "ring"
    RECTANGLE = "rectangle"
    BOX = "box"
    HOLLOW_TORUS = "hollow_torus"
    FILE = "file"


class LinearSolverChoice(StrEnum):
    """Sparse direct solver backend."""

    AUTO = "auto"
    PARDISO = "pardiso"
    SUPERLU = "superlu"


class FactorPrecisionChoice(StrEnum):
    """Floating-point precision of the linear solver's factors."""

    AUTO = "auto"
    DOUBLE = "double"
    SINGLE = "single"


class ContactMethod(StrEnum):
    """Contact discretisation."""

    MORTAR = "mortar"
    NODE_TO_SEGMENT = "node_to_segment"


class ImpactTreatment(StrEnum):
    """How the contact constraint enters the time step."""

    ENERGY_CONSISTENT = "energy_consistent"
    PLAIN = "plain"


#: Node and facet set names that each built-in generator provides (same names for both kinds).
GENERATOR_SETS: Mapping[MeshGenerator, tuple[str, ...]] = MappingProxyType(
    {
        MeshGenerator.RING: ("outer", "inner"),
        MeshGenerator.RECTANGLE: ("left", "right", "bottom", "top"),
        MeshGenerator.BOX: ("xmin", "xmax", "ymin", "ymax", "zmin", "zmax"),
        MeshGenerator.HOLLOW_TORUS: ("outer", "inner"),
    }
)


# --------------------------------------------------------------------------------------------
# Checking helpers (shared with the loader)
# --------------------------------------------------------------------------------------------


def short_repr(value: object, limit: int = 80) -> str:
    """``repr(value)``, shortened to ``limit`` characters."""
    text = repr(value)
    return text if len(text) <= limit else text[: limit - 3] + "..."


def did_you_mean(word: str, candidates: Iterable[str]) -> str:
    """``", did you mean 'x'?"`` for the closest candidate, or ``""`` when none is close."""
    match = difflib.get_close_matches(word, list(candidates), n=1, cutoff=0.7)
    return f", did you mean {match[0]!r}?" if match else ""


def join_key(prefix: str, key: str) -> str:
    """Join two key paths: ``join_key("body[0]", "mesh")``, ``join_key("center", "[1]")``."""
    if not key:
        return prefix
    if not prefix:
        return key
    return prefix + key if key.startswith("[") else f"{prefix}.{key}"


def bad_value(key: str, what: str, value: object) -> ScenarioError:
    """A :class:`ScenarioError` ``"<key>: <what> (got <repr>)"``."""
    return ScenarioError(key, f"{what} (got {short_repr(value)})")


def _fmt(bound: float) -> str:
    return str(int(bound)) if float(bound).is_integer() else repr(float(bound))


def _range_text(gt: float | None, ge: float | None, lt: float | None, le: float | None) -> str:
    """``"x > 0"``, ``"x >= 3"``, ``"0 < x < 1"``, ``"1 <= x <= 1000"``."""
    low = f"{_fmt(gt)} <" if gt is not None else (f"{_fmt(ge)} <=" if ge is not None else "")
    high = f"< {_fmt(lt)}" if lt is not None else (f"<= {_fmt(le)}" if le is not None else "")
    if low and high:
        return f"{low} x {high}"
    if gt is not None:
        return f"x > {_fmt(gt)}"
    if ge is not None:
        return f"x >= {_fmt(ge)}"
    return f"x {high}" if high else "x"


def check_float(
    value: object,
    key: str,
    *,
    gt: float | None = None,
    ge: float | None = None,
    lt: float | None = None,
    le: float | None = None,
    range_text: str | None = None,
) -> float:
    """A finite real number (ints accepted, bools rejected) within the given bounds."""
    if not isinstance(value, numbers.Real) or isinstance(value, bool):
        raise bad_value(key, "expected a number", value)
    try:
        x = float(value)
    except OverflowError:
        x = math.inf
    ok = math.isfinite(x)
    ok = ok and (gt is None or x > gt) and (ge is None or x >= ge)
    ok = ok and (lt is None or x < lt) and (le is None or x <= le)
    if not ok:
        text = range_text or _range_text(gt, ge, lt, le)
        allowed = "a finite number" if text == "x" else f"finite {text}"
        raise bad_value(key, f"out of range, allowed: {allowed}", value)
    return x


def check_int(value: object, key: str, *, ge: int | None = None, le: int | None = None) -> int:
    """An integer (floats and bools rejected) within ``[ge, le]``."""
    if not isinstance(value, numbers.Integral) or isinstance(value, bool):
        raise bad_value(key, "expected an integer", value)
    n = int(value)
    if (ge is not None and n < ge) or (le is not None and n > le):
        raise bad_value(key, f"out of range, allowed: {_range_text(None, ge, None, le)}", value)
    return n


def check_str(value: object, key: str, *, allow_empty: bool = True) -> str:
    """A string (non-empty unless ``allow_empty``)."""
    if not isinstance(value, str):
        raise bad_value(key, "expected a string", value)
    if not allow_empty and not value:
        raise bad_value(key, "must not be empty", value)
    return value


def _as_list(value: object) -> list[Any] | None:
    if isinstance(value, list | tuple):
        return list(value)
    tolist = getattr(value, "tolist", None)  # numpy arrays
    if callable(tolist) and not isinstance(value, str | bytes):
        out = tolist()
        return out if isinstance(out, list) else None
    return None


def check_vector(
    value: object,
    key: str,
    n: int | tuple[int, ...],
    *,
    gt: float | None = None,
) -> tuple[float, ...]:
    """A list of ``n`` finite numbers (``n`` may be a tuple of admissible lengths)."""
    lengths = (n,) if isinstance(n, int) else n
    items = _as_list(value)
    what = " or ".join(str(k) for k in lengths)
    if items is None or len(items) not in lengths:
        raise bad_value(key, f"expected a list of {what} numbers", value)
    return tuple(check_float(x, f"{key}[{i}]", gt=gt) for i, x in enumerate(items))


def check_int_vector(value: object, key: str, n: int, *, ge: int) -> tuple[int, ...]:
    """A list of ``n`` integers ``>= ge``."""
    items = _as_list(value)
    if items is None or len(items) != n:
        raise bad_value(key, f"expected a list of {n} integers", value)
    return tuple(check_int(x, f"{key}[{i}]", ge=ge) for i, x in enumerate(items))


def check_str_list(value: object, key: str) -> tuple[str, ...]:
    """A list of non-empty strings."""
    items = _as_list(value)
    if items is None:
        raise bad_value(key, "expected a list of strings", value)
    return tuple(check_str(x, f"{key}[{i}]", allow_empty=False) for i, x in enumerate(items))


_E = TypeVar("_E", bound=StrEnum)
_T = TypeVar("_T")


def check_enum(cls: type[_E], value: object, key: str) -> _E:
    """A member of ``cls`` given as itself or as its value string."""
    if isinstance(value, cls):
        return value
    if not isinstance(value, str):
        raise bad_value(key, "expected a string", value)
    try:
        return cls(value)
    except ValueError:
        allowed = [m.value for m in cls]
        listed = ", ".join(repr(a) for a in allowed)
        raise bad_value(
            key, f"unknown value, expected one of {listed}{did_you_mean(value, allowed)}", value
        ) from None


def _set(obj: object, name: str, value: object) -> None:
    object.__setattr__(obj, name, value)


def _check_cell_count(n_cells: int, key: str, formula: str) -> None:
    if n_cells > MAX_CELLS_PER_BODY:
        raise ScenarioError(
            key,
            f"{formula} = {n_cells} cells exceed the limit of {MAX_CELLS_PER_BODY} cells per body"
            f" (got {n_cells})",
        )


# --------------------------------------------------------------------------------------------
# Simulation and solver
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True, slots=True, kw_only=True)
class SimulationSpec:
    """The ``[simulation]`` table: time integration and output.

    Attributes:
        integrator: Time integration scheme.
        time_step: Step size, > 0.
        end_time: Final time, >= 0 (the run starts at t = 0).
        output_every: Write a frame every this many steps (0: only the first and the last).
        mass: Consistent or lumped mass matrix.
        hht_alpha: HHT-alpha parameter in [-1/3, 0] (used by ``integrator = "hht"``).
        segmentation_times: Times at which the 3D mortar segmentation (the clip polygons of
            every contact pair) is written as ``segmentation_t<time>.vtu``: at the first
            accepted step that reaches each time (at most 100 times; none is written where no
            pair overlaps or after ``end_time``).
        description: Free text (a top-level ``description`` in TOML lands here).
        adaptive: Adaptive step size: a failed step is retried with half the step (down to
            ``min_time_step``), and the step grows by ``step_growth`` after every
            ``grow_after`` accepted steps in a row (up to ``max_time_step``). Without it the
            step is ``time_step`` throughout and a failed step is halved at most
            ``solver.max_step_cuts`` times, each half landing back on the nominal step times.
        min_time_step: Smallest step of the adaptive control, > 0 and <= ``time_step``; 0 (the
            default) stands for ``time_step / 2**solver.max_step_cuts``.
        max_time_step: Largest step of the adaptive control, >= ``time_step``; 0 (the default)
            stands for ``time_step``.
        step_growth: Factor of each step increase, 1 < x <= 4.
        grow_after: Accepted steps in a row before the step grows, 1..1000.
    """

    integrator: IntegratorKind = IntegratorKind.ENERGY_MOMENTUM
    time_step: float
    end_time: float
    output_every: int = 10
    mass: MassKind = MassKind.CONSISTENT
    hht_alpha: float = -0.1
    segmentation_times: tuple[float, ...] = ()
    description: str = ""
    adaptive: bool = False
    min_time_step: float = 0.0
    max_time_step: float = 0.0
    step_growth: float = 1.5
    grow_after: int = 4

    def __post_init__(self) -> None:
        _set(self, "integrator", check_enum(IntegratorKind, self.integrator, "integrator"))
        _set(self, "time_step", check_float(self.time_step, "time_step", gt=0.0))
        _set(self, "end_time", check_float(self.end_time, "end_time", ge=0.0))
        _set(self, "output_every", check_int(self.output_every, "output_every", ge=0))
        _set(self, "mass", check_enum(MassKind, self.mass, "mass"))
        _set(
            self,
            "hht_alpha",
            check_float(
                self.hht_alpha, "hht_alpha", ge=-1.0 / 3.0, le=0.0, range_text="-1/3 <= x <= 0"
            ),
        )
        times = _as_list(self.segmentation_times)
        if times is None or len(times) > 100:
            raise bad_value(
                "segmentation_times",
                "expected a list of at most 100 times",
                self.segmentation_times,
            )
        _set(
            self,
            "segmentation_times",
            tuple(
                sorted(
                    check_float(x, f"segmentation_times[{i}]", ge=0.0) for i, x in enumerate(times)
                )
            ),
        )
        _set(self, "description", check_str(self.description, "description"))
        if not isinstance(self.adaptive, bool):
            raise bad_value("adaptive", "expected true or false", self.adaptive)
        dt = self.time_step
        _set(
            self,
            "min_time_step",
            check_float(
                self.min_time_step, "min_time_step", ge=0.0, le=dt,
                range_text=f"0 <= x <= time_step = {dt:g}",
            ),
        )  # fmt: skip
        mx = check_float(self.max_time_step, "max_time_step", ge=0.0)
        if 0.0 < mx < dt:
            raise bad_value("max_time_step", f"must be 0 or >= time_step = {dt:g}", mx)
        _set(self, "max_time_step", mx)
        _set(
            self,
            "step_growth",
            check_float(self.step_growth, "step_growth", gt=1.0, le=4.0),
        )
        _set(self, "grow_after", check_int(self.grow_after, "grow_after", ge=1, le=1000))


@dataclass(frozen=True, slots=True, kw_only=True)
class SolverSpec:
    """The ``[solver]`` table: Newton iteration and linear solver.

    Attributes:
        linear_solver: Sparse direct solver backend.
        residual_tolerance: Relative residual tolerance, 0 < x < 1.
        increment_tolerance: Relative increment tolerance, 0 < x < 1.
        max_iterations: Newton iterations per step, 1..1000.
        max_step_cuts: Times a step may be halved after a failed solve, 0..20.
        max_active_set_iterations: Contact active-set updates per step, 1..1000.
        contact_tolerance: Relative tolerance for gap admissibility in the KKT check of the
            contact constraints (relative to the model size), 0 < x < 1.
        reuse_factorisation: Let later iterates and steps of a dynamic run without held or
            prescribed rows start from the last factorisation of the Newton matrix (a fresh one
            is made whenever the residual falls by less than a factor 10 per iteration, 0.3
            with contact rows; changed contact rows, and in a later step all of them, go
            through a bordered system); such steps iterate to the rounding level. false: a new
            factorisation every iteration.
        factor_precision: Precision of the linear solver's factors: ``single`` halves their
            memory and takes about 0.6 times as long to factorise and substitute; Newton still
            evaluates its residual, and so converges, in double precision (each solve leaves a
            relative error of about 1e-7, which the next iterations remove); a factorisation
            that is singular in single precision, or whose first solve misses 1e-4 relative,
            is repeated in double precision. ``auto``: single for Newton matrices of 20 000
            unknowns or more, double below.
        reproducible: Run PARDISO in its conditional numerical reproducibility mode: the same
            results bit for bit from run to run on the same machine and thread count (its
            parallel factorisation and substitutions otherwise differ at rounding level, and a
            long run may take another path), with substitutions about twice as slow. SuperLU
            is always reproducible.
    """

    linear_solver: LinearSolverChoice = LinearSolverChoice.AUTO
    residual_tolerance: float = 1e-10
    increment_tolerance: float = 1e-10
    max_iterations: int = 30
    max_step_cuts: int = 4
    max_active_set_iterations: int = 25
    contact_tolerance: float = 1e-10
    reuse_factorisation: bool = True
    factor_precision: FactorPrecisionChoice = FactorPrecisionChoice.AUTO
    reproducible: bool = False

    def __post_init__(self) -> None:
        _set(
            self,
            "linear_solver",
            check_enum(LinearSolverChoice, self.linear_solver, "linear_solver"),
        )
        _set(
            self,
            "factor_precision",
            check_enum(FactorPrecisionChoice, self.factor_precision, "factor_precision"),
        )
        for name in ("residual_tolerance", "increment_tolerance"):
            _set(self, name, check_float(getattr(self, name), name, gt=0.0, lt=1.0))
        _set(
            self, "max_iterations", check_int(self.max_iterations, "max_iterations", ge=1, le=1000)
        )
        _set(self, "max_step_cuts", check_int(self.max_step_cuts, "max_step_cuts", ge=0, le=20))
        _set(
            self,
            "max_active_set_iterations",
            check_int(self.max_active_set_iterations, "max_active_set_iterations", ge=1, le=1000),
        )
        _set(
            self,
            "contact_tolerance",
            check_float(self.contact_tolerance, "contact_tolerance", gt=0.0, lt=1.0),
        )
        for name in ("reuse_factorisation", "reproducible"):
            if not isinstance(getattr(self, name), bool):
                raise bad_value(name, "expected true or false", getattr(self, name))


# --------------------------------------------------------------------------------------------
# Meshes
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True, slots=True, kw_only=True)
class RingMeshSpec:
    """A 2D annulus of quad4 cells (``generator = "ring"``); sets ``outer``, ``inner``.

    Attributes:
        center: Centre of the annulus.
        inner_radius: Inner radius, > 0 and < ``outer_radius``.
        outer_radius: Outer radius, > 0.
        cells_around: Cells in the circumferential direction, >= 3.
        cells_through: Cells through the wall (radially), >= 1.
    """

    center: tuple[float, float] = (0.0, 0.0)
    inner_radius: float
    outer_radius: float
    cells_around: int
    cells_through: int

    def __post_init__(self) -> None:
        _set(self, "center", check_vector(self.center, "center", 2))
        _set(self, "inner_radius", check_float(self.inner_radius, "inner_radius", gt=0.0))
        _set(self, "outer_radius", check_float(self.outer_radius, "outer_radius", gt=0.0))
        if self.inner_radius >= self.outer_radius:
            raise bad_value(
                "inner_radius",
                f"must be smaller than outer_radius = {self.outer_radius!r}",
                self.inner_radius,
            )
        _set(self, "cells_around", check_int(self.cells_around, "cells_around", ge=3))
        _set(self, "cells_through", check_int(self.cells_through, "cells_through", ge=1))
        _check_cell_count(self.n_cells, "", "cells_around * cells_through")

    @property
    def generator(self) -> MeshGenerator:
        """The generator name."""
        return MeshGenerator.RING

    @property
    def dim(self) -> int:
        """Spatial dimension."""
        return 2

    @property
    def n_cells(self) -> int:
        """Number of cells the generator makes."""
        return self.cells_around * self.cells_through

    @property
    def named_sets(self) -> tuple[str, ...] | None:
        """Node/facet set names the generator provides."""
        return GENERATOR_SETS[MeshGenerator.RING]


@dataclass(frozen=True, slots=True, kw_only=True)
class RectangleMeshSpec:
    """A 2D axis-aligned rectangle of quad4 cells; sets ``left``, ``right``, ``bottom``, ``top``.

    Attributes:
        origin: Lower-left corner ``(x0, y0)``.
        size: Side lengths ``(lx, ly)``, each > 0.
        cells: Cell counts ``(nx, ny)``, each >= 1.
    """

    origin: tuple[float, float] = (0.0, 0.0)
    size: tuple[float, float]
    cells: tuple[int, int]

    def __post_init__(self) -> None:
        _set(self, "origin", check_vector(self.origin, "origin", 2))
        _set(self, "size", check_vector(self.size, "size", 2, gt=0.0))
        _set(self, "cells", check_int_vector(self.cells, "cells", 2, ge=1))
        _check_cell_count(self.n_cells, "cells", "cells[0] * cells[1]")

    @property
    def generator(self) -> MeshGenerator:
        """The generator name."""
        return MeshGenerator.RECTANGLE

    @property
    def dim(self) -> int:
        """Spatial dimension."""
        return 2

    @property
    def n_cells(self) -> int:
        """Number of cells the generator makes."""
        return self.cells[0] * self.cells[1]

    @property
    def named_sets(self) -> tuple[str, ...] | None:
        """Node/facet set names the generator provides."""
        return GENERATOR_SETS[MeshGenerator.RECTANGLE]


@dataclass(frozen=True, slots=True, kw_only=True)
class BoxMeshSpec:
    """A 3D axis-aligned box of hex8 cells; sets ``xmin`` ... ``zmax``.

    Attributes:
        origin: Minimum corner ``(x0, y0, z0)``.
        size: Side lengths ``(lx, ly, lz)``, each > 0.
        cells: Cell counts ``(nx, ny, nz)``, each >= 1.
    """

    origin: tuple[float, float, float] = (0.0, 0.0, 0.0)
    size: tuple[float, float, float]
    cells: tuple[int, int, int]

    def __post_init__(self) -> None:
        _set(self, "origin", check_vector(self.origin, "origin", 3))
        _set(self, "size", check_vector(self.size, "size", 3, gt=0.0))
        _set(self, "cells", check_int_vector(self.cells, "cells", 3, ge=1))
        _check_cell_count(self.n_cells, "cells", "cells[0] * cells[1] * cells[2]")

    @property
    def generator(self) -> MeshGenerator:
        """The generator name."""
        return MeshGenerator.BOX

    @property
    def dim(self) -> int:
        """Spatial dimension."""
        return 3

    @property
    def n_cells(self) -> int:
        """Number of cells the generator makes."""
        return self.cells[0] * self.cells[1] * self.cells[2]

    @property
    def named_sets(self) -> tuple[str, ...] | None:
        """Node/facet set names the generator provides."""
        return GENERATOR_SETS[MeshGenerator.BOX]


@dataclass(frozen=True, slots=True, kw_only=True)
class HollowTorusMeshSpec:
    """A 3D torus with a hollow tube of hex8 cells; sets ``outer``, ``inner`` (tube walls).

    Attributes:
        center: Center of the torus.
        axis: Symmetry axis (non-zero; not normalised here).
        major_radius: Distance from the center to the tube's center line.
        tube_outer_radius: Outer radius of the tube, < major_radius.
        wall_thickness: Tube wall thickness, < tube_outer_radius.
        cells_major: Cells around the symmetry axis, >= 3.
        cells_minor: Cells around the tube, >= 3.
        cells_wall: Cells through the wall, >= 1.
    """

    center: tuple[float, float, float] = (0.0, 0.0, 0.0)
    axis: tuple[float, float, float] = (0.0, 0.0, 1.0)
    major_radius: float
    tube_outer_radius: float
    wall_thickness: float
    cells_major: int
    cells_minor: int
    cells_wall: int

    def __post_init__(self) -> None:
        _set(self, "center", check_vector(self.center, "center", 3))
        _set(self, "axis", check_vector(self.axis, "axis", 3))
        if math.hypot(*self.axis) == 0.0:
            raise bad_value("axis", "must be a non-zero vector", self.axis)
        _set(self, "major_radius", check_float(self.major_radius, "major_radius", gt=0.0))
        _set(
            self,
            "tube_outer_radius",
            check_float(self.tube_outer_radius, "tube_outer_radius", gt=0.0),
        )
        if self.tube_outer_radius >= self.major_radius:
            raise bad_value(
                "tube_outer_radius",
                f"must be smaller than major_radius = {self.major_radius!r}",
                self.tube_outer_radius,
            )
        _set(self, "wall_thickness", check_float(self.wall_thickness, "wall_thickness", gt=0.0))
        if self.wall_thickness >= self.tube_outer_radius:
            raise bad_value(
                "wall_thickness",
                f"must be smaller than tube_outer_radius = {self.tube_outer_radius!r}",
                self.wall_thickness,
            )
        _set(self, "cells_major", check_int(self.cells_major, "cells_major", ge=3))
        _set(self, "cells_minor", check_int(self.cells_minor, "cells_minor", ge=3))
        _set(self, "cells_wall", check_int(self.cells_wall, "cells_wall", ge=1))
        _check_cell_count(self.n_cells, "", "cells_major * cells_minor * cells_wall")

    @property
    def generator(self) -> MeshGenerator:
        """The generator name."""
        return MeshGenerator.HOLLOW_TORUS

    @property
    def dim(self) -> int:
        """Spatial dimension."""
        return 3

    @property
    def n_cells(self) -> int:
        """Number of cells the generator makes."""
        return self.cells_major * self.cells_minor * self.cells_wall

    @property
    def named_sets(self) -> tuple[str, ...] | None:
        """Node/facet set names the generator provides."""
        return GENERATOR_SETS[MeshGenerator.HOLLOW_TORUS]


@dataclass(frozen=True, slots=True, kw_only=True)
class FileMeshSpec:
    """A mesh read from a file (``generator = "file"``).

    The loader resolves ``path`` against the scenario file's folder and checks that it exists;
    set names are checked only when the mesh is read.

    Attributes:
        path: The mesh file.
        dim: Spatial dimension of the mesh, 2 or 3 (needed before the file is read).
    """

    path: Path
    dim: int

    def __post_init__(self) -> None:
        if isinstance(self.path, str):
            if not self.path:
                raise bad_value("path", "must not be empty", self.path)
            _set(self, "path", Path(self.path))
        elif not isinstance(self.path, Path):
            raise bad_value("path", "expected a path string", self.path)
        _set(self, "dim", check_int(self.dim, "dim", ge=2, le=3))

    @property
    def generator(self) -> MeshGenerator:
        """The generator name."""
        return MeshGenerator.FILE

    @property
    def named_sets(self) -> tuple[str, ...] | None:
        """``None``: set names are known only once the file is read."""
        return None


MeshSpec = RingMeshSpec | RectangleMeshSpec | BoxMeshSpec | HollowTorusMeshSpec | FileMeshSpec

#: Mesh spec class of each generator.
MESH_SPEC_TYPES: Mapping[MeshGenerator, type[MeshSpec]] = MappingProxyType(
    {
        MeshGenerator.RING: RingMeshSpec,
        MeshGenerator.RECTANGLE: RectangleMeshSpec,
        MeshGenerator.BOX: BoxMeshSpec,
        MeshGenerator.HOLLOW_TORUS: HollowTorusMeshSpec,
        MeshGenerator.FILE: FileMeshSpec,
    }
)


# --------------------------------------------------------------------------------------------
# Material, boundary conditions, bodies
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True, slots=True, kw_only=True)
class MaterialSpec:
    """A body's hyperelastic material.

    Attributes:
        model: Material law.
        youngs_modulus: Young's modulus E > 0.
        poisson_ratio: Poisson's ratio nu, -1 < nu < 0.5.
        density: Reference mass density > 0.
    """

    model: MaterialModel
    youngs_modulus: float
    poisson_ratio: float
    density: float

    def __post_init__(self) -> None:
        _set(self, "model", check_enum(MaterialModel, self.model, "model"))
        _set(self, "youngs_modulus", check_float(self.youngs_modulus, "youngs_modulus", gt=0.0))
        _set(
            self,
            "poisson_ratio",
            check_float(self.poisson_ratio, "poisson_ratio", gt=-1.0, lt=0.5),
        )
        _set(self, "density", check_float(self.density, "density", gt=0.0))


@dataclass(frozen=True, slots=True, kw_only=True)
class PrescribedMotionSpec:
    """A ``[[body.prescribed]]`` entry: a displacement imposed on a node set.

    Attributes:
        node_set: Name of the node set.
        displacement: Final displacement, one entry per coordinate.
        ramp_time: The displacement grows linearly from 0 over this time (0: at once).
    """

    node_set: str
    displacement: tuple[float, ...]
    ramp_time: float = 0.0

    def __post_init__(self) -> None:
        _set(self, "node_set", check_str(self.node_set, "node_set", allow_empty=False))
        _set(self, "displacement", check_vector(self.displacement, "displacement", (2, 3)))
        _set(self, "ramp_time", check_float(self.ramp_time, "ramp_time", ge=0.0))


@dataclass(frozen=True, slots=True, kw_only=True)
class TractionSpec:
    """A ``[[body.traction]]`` entry: a dead-load traction (force per reference area) on facets.

    Attributes:
        facet_set: Name of the facet set.
        traction: Final traction vector, one entry per coordinate.
        ramp_time: The traction grows linearly from 0 over this time (0: at once).
    """

    facet_set: str
    traction: tuple[float, ...]
    ramp_time: float = 0.0

    def __post_init__(self) -> None:
        _set(self, "facet_set", check_str(self.facet_set, "facet_set", allow_empty=False))
        _set(self, "traction", check_vector(self.traction, "traction", (2, 3)))
        _set(self, "ramp_time", check_float(self.ramp_time, "ramp_time", ge=0.0))


_MESH_TYPES = (RingMeshSpec, RectangleMeshSpec, BoxMeshSpec, HollowTorusMeshSpec, FileMeshSpec)


def _check_set_name(name: str, key: str, kind: str, mesh: MeshSpec) -> None:
    known = mesh.named_sets
    if known is not None and name not in known:
        raise ScenarioError(
            key,
            f"unknown {kind} set {name!r} of generator {mesh.generator.value}; "
            f"known: {', '.join(known)}{did_you_mean(name, known)}",
        )


@dataclass(frozen=True, slots=True, kw_only=True)
class BodySpec:
    """A ``[[body]]`` entry.

    Attributes:
        name: Unique name of letters, digits, ``_`` and ``-``.
        mesh: Where the mesh comes from.
        material: Material law and parameters.
        thickness: Out-of-plane thickness of a 2D body (3D bodies keep the default 1.0).
        initial_velocity: Initial translational velocity, one entry per coordinate
            (an empty tuple, the default, stands for zeros).
        initial_angular_velocity: Initial rigid rotation rate: ``(omega_z,)`` in 2D,
            ``(wx, wy, wz)`` in 3D (an empty tuple, the default, stands for zeros). In TOML a
            2D body gives a scalar.
        fixed: Node sets held fixed.
        prescribed: Prescribed displacements.
        traction: Dead-load tractions.
    """

    name: str
    mesh: MeshSpec
    material: MaterialSpec
    thickness: float = 1.0
    initial_velocity: tuple[float, ...] = ()
    initial_angular_velocity: tuple[float, ...] = ()
    fixed: tuple[str, ...] = ()
    prescribed: tuple[PrescribedMotionSpec, ...] = ()
    traction: tuple[TractionSpec, ...] = ()

    def __post_init__(self) -> None:
        check_str(self.name, "name")
        if not _NAME_RE.fullmatch(self.name):
            raise bad_value(
                "name", "must be a non-empty name of letters, digits, '_' and '-'", self.name
            )
        if not isinstance(self.mesh, _MESH_TYPES):
            raise bad_value("mesh", "expected a mesh spec", self.mesh)
        if not isinstance(self.material, MaterialSpec):
            raise bad_value("material", "expected a MaterialSpec", self.material)
        dim = self.mesh.dim
        thickness = check_float(self.thickness, "thickness", gt=0.0)
        if dim == 3 and thickness != 1.0:
            raise bad_value(
                "thickness", "is only meaningful for 2D meshes; remove it for a 3D mesh", thickness
            )
        _set(self, "thickness", thickness)

        v0 = self.initial_velocity
        if isinstance(v0, tuple) and not v0:
            _set(self, "initial_velocity", (0.0,) * dim)
        else:
            _set(self, "initial_velocity", check_vector(v0, "initial_velocity", dim))

        w0: object = self.initial_angular_velocity
        if isinstance(w0, tuple) and not w0:
            _set(self, "initial_angular_velocity", (0.0,) * (1 if dim == 2 else 3))
        elif dim == 2:
            items = _as_list(w0)
            if items is not None and len(items) == 1:
                w0 = items[0]
            elif items is not None:
                raise bad_value(
                    "initial_angular_velocity",
                    "expected a number (2D: the rate about the out-of-plane axis)",
                    w0,
                )
            rate = check_float(w0, "initial_angular_velocity")
            _set(self, "initial_angular_velocity", (rate,))
        else:
            _set(
                self,
                "initial_angular_velocity",
                check_vector(w0, "initial_angular_velocity", 3),
            )

        fixed = check_str_list(self.fixed, "fixed")
        for i, set_name in enumerate(fixed):
            _check_set_name(set_name, f"fixed[{i}]", "node", self.mesh)
            if set_name in fixed[:i]:
                raise bad_value(f"fixed[{i}]", "node set listed twice", set_name)
        _set(self, "fixed", fixed)

        prescribed = self._entries(self.prescribed, "prescribed", PrescribedMotionSpec)
        seen: dict[str, int] = {}
        for i, p in enumerate(prescribed):
            key = f"prescribed[{i}]"
            _check_set_name(p.node_set, f"{key}.node_set", "node", self.mesh)
            if p.node_set in fixed:
                raise bad_value(f"{key}.node_set", "node set is also listed in fixed", p.node_set)
            if p.node_set in seen:
                raise bad_value(
                    f"{key}.node_set",
                    f"node set already prescribed by prescribed[{seen[p.node_set]}]",
                    p.node_set,
                )
            seen[p.node_set] = i
            if len(p.displacement) != dim:
                raise bad_value(
                    f"{key}.displacement", f"expected a list of {dim} numbers", p.displacement
                )
        _set(self, "prescribed", prescribed)

        traction = self._entries(self.traction, "traction", TractionSpec)
        for i, t in enumerate(traction):
            key = f"traction[{i}]"
            _check_set_name(t.facet_set, f"{key}.facet_set", "facet", self.mesh)
            if len(t.traction) != dim:
                raise bad_value(f"{key}.traction", f"expected a list of {dim} numbers", t.traction)
        _set(self, "traction", traction)

    @staticmethod
    def _entries(value: object, key: str, cls: type[_T]) -> tuple[_T, ...]:
        items = _as_list(value)
        if items is None:
            raise bad_value(key, f"expected a list of {cls.__name__}", value)
        for i, item in enumerate(items):
            if not isinstance(item, cls):
                raise bad_value(f"{key}[{i}]", f"expected a {cls.__name__}", item)
        return tuple(items)

    @property
    def dim(self) -> int:
        """Spatial dimension of the body's mesh."""
        return self.mesh.dim


# --------------------------------------------------------------------------------------------
# Contact
# --------------------------------------------------------------------------------------------


def _split_surface(text: str) -> tuple[str, str | None]:
    body, dot, facet_set = text.partition(".")
    return body, (facet_set if dot else None)


def _check_surface(value: object, key: str) -> str:
    text = check_str(value, key, allow_empty=False)
    body, facet_set = _split_surface(text)
    if not _NAME_RE.fullmatch(body) or (
        facet_set is not None and (not facet_set or facet_set != facet_set.strip())
    ):
        raise bad_value(
            key,
            "expected a body name or 'body.facet_set' (a body name is letters, digits, '_'"
            " and '-')",
            text,
        )
    return text


@dataclass(frozen=True, slots=True, kw_only=True)
class ContactSpec:
    """A ``[[contact]]`` entry: one contact pair between the boundaries of two bodies.

    A surface is given as ``"body"`` (the body's whole boundary) or ``"body.facet_set"`` (one
    named facet set of the body).

    Attributes:
        nonmortar: Nonmortar (slave) surface.
        mortar: Mortar (master) surface, on another body (self-contact is not supported).
        method: Contact discretisation.
        impact: Energy-consistent or plain treatment of the contact constraint in time.
        search_margin: Broad-phase search margin as a multiple of the largest contact facet
            length (in 3D the square root of the largest face area), >= 0.
    """

    nonmortar: str
    mortar: str
    method: ContactMethod = ContactMethod.MORTAR
    impact: ImpactTreatment = ImpactTreatment.ENERGY_CONSISTENT
    search_margin: float = 1.0

    def __post_init__(self) -> None:
        _set(self, "nonmortar", _check_surface(self.nonmortar, "nonmortar"))
        _set(self, "mortar", _check_surface(self.mortar, "mortar"))
        if self.mortar_body == self.nonmortar_body:
            raise bad_value(
                "mortar",
                f"nonmortar and mortar are both on body {self.nonmortar_body!r};"
                " self-contact is not supported",
                self.mortar,
            )
        _set(self, "method", check_enum(ContactMethod, self.method, "method"))
        _set(self, "impact", check_enum(ImpactTreatment, self.impact, "impact"))
        _set(self, "search_margin", check_float(self.search_margin, "search_margin", ge=0.0))

    @property
    def nonmortar_body(self) -> str:
        """Name of the nonmortar body."""
        return _split_surface(self.nonmortar)[0]

    @property
    def nonmortar_set(self) -> str | None:
        """Nonmortar facet set name; ``None`` means the body's whole boundary."""
        return _split_surface(self.nonmortar)[1]

    @property
    def mortar_body(self) -> str:
        """Name of the mortar body."""
        return _split_surface(self.mortar)[0]

    @property
    def mortar_set(self) -> str | None:
        """Mortar facet set name; ``None`` means the body's whole boundary."""
        return _split_surface(self.mortar)[1]


_Surface = tuple[str, str | None]


def _surfaces_overlap(a: _Surface, b: _Surface) -> bool:
    """Whether two surfaces share facets for sure (same body, and a whole boundary or same set)."""
    return a[0] == b[0] and (a[1] is None or b[1] is None or a[1] == b[1])


def _pair_clash(a: ContactSpec, b: ContactSpec, b_key: str) -> str | None:
    """How pair ``a`` repeats the earlier pair ``b`` (declared at ``b_key``), or ``None``."""
    a_nm: _Surface = (a.nonmortar_body, a.nonmortar_set)
    a_m: _Surface = (a.mortar_body, a.mortar_set)
    b_nm: _Surface = (b.nonmortar_body, b.nonmortar_set)
    b_m: _Surface = (b.mortar_body, b.mortar_set)
    earlier = f"{b_key} ({b.nonmortar!r} / {b.mortar!r})"
    if (a_nm, a_m) == (b_nm, b_m):
        return f"repeats {earlier}"
    if (a_nm, a_m) == (b_m, b_nm):
        return f"repeats {earlier} with nonmortar and mortar swapped"
    if (_surfaces_overlap(a_nm, b_nm) and _surfaces_overlap(a_m, b_m)) or (
        _surfaces_overlap(a_nm, b_m) and _surfaces_overlap(a_m, b_nm)
    ):
        return f"overlaps {earlier} (a whole boundary includes all of its facet sets)"
    return None


def _check_contacts(
    value: object, bodies: Mapping[str, BodySpec], dim: int
) -> tuple[ContactSpec, ...]:
    """Check the contact pairs of a scenario against its bodies (keys ``contact[i]...``)."""
    items = _as_list(value)
    if items is None:
        raise bad_value("contact", "expected a list of ContactSpec", value)
    for i, c in enumerate(items):
        key = f"contact[{i}]"
        if not isinstance(c, ContactSpec):
            raise bad_value(key, "expected a ContactSpec", c)
        for which, body_name, set_name in (
            ("nonmortar", c.nonmortar_body, c.nonmortar_set),
            ("mortar", c.mortar_body, c.mortar_set),
        ):
            skey = f"{key}.{which}"
            body = bodies.get(body_name)
            if body is None:
                match = difflib.get_close_matches(body_name, list(bodies), n=1, cutoff=0.7)
                hint = f"did you mean {match[0]!r}?" if match else f"known: {', '.join(bodies)}"
                raise ScenarioError(skey, f"unknown body {body_name!r}; {hint}")
            if set_name is not None:
                _check_set_name(set_name, skey, "facet", body.mesh)
        for j, earlier in enumerate(items[:i]):
            clash = _pair_clash(c, earlier, f"contact[{j}]")
            if clash is not None:
                raise ScenarioError(
                    key,
                    f"pair declared twice: {c.nonmortar!r} / {c.mortar!r} {clash};"
                    " declare each pair once",
                )
    return tuple(items)


# --------------------------------------------------------------------------------------------
# Scenario
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True, slots=True, kw_only=True)
class Scenario:
    """A complete, validated scenario.

    Attributes:
        simulation: Time integration and output.
        solver: Newton iteration and linear solver.
        bodies: One or more bodies of the same dimension, with unique names.
        contacts: Contact pairs between the bodies (``[[contact]]`` in TOML; 2D or 3D).
        base_dir: Folder the scenario was read from (relative paths were resolved against it);
            not part of equality.
        name: Scenario name (a top-level ``name`` key, else the file's stem).
    """

    simulation: SimulationSpec
    solver: SolverSpec = field(default_factory=SolverSpec)
    bodies: tuple[BodySpec, ...]
    contacts: tuple[ContactSpec, ...] = ()
    base_dir: Path | None = field(default=None, compare=False)
    name: str = ""

    def __post_init__(self) -> None:
        if not isinstance(self.simulation, SimulationSpec):
            raise bad_value("simulation", "expected a SimulationSpec", self.simulation)
        if not isinstance(self.solver, SolverSpec):
            raise bad_value("solver", "expected a SolverSpec", self.solver)
        bodies = _as_list(self.bodies)
        if bodies is None:
            raise bad_value("body", "expected a list of bodies", self.bodies)
        if not bodies:
            raise bad_value("body", "at least one body is required", self.bodies)
        names: dict[str, int] = {}
        for i, body in enumerate(bodies):
            if not isinstance(body, BodySpec):
                raise bad_value(f"body[{i}]", "expected a BodySpec", body)
            if body.name in names:
                raise bad_value(
                    f"body[{i}].name",
                    f"duplicate body name (also body[{names[body.name]}])",
                    body.name,
                )
            names[body.name] = i
            if body.dim != bodies[0].dim:
                raise bad_value(
                    f"body[{i}].mesh",
                    f"dimension {body.dim} differs from body[0] (dimension {bodies[0].dim});"
                    " all bodies must have the same dimension",
                    body.mesh.generator.value,
                )
        total = sum(getattr(b.mesh, "n_cells", 0) for b in bodies)
        if total > MAX_CELLS_PER_BODY:
            raise bad_value(
                "body",
                f"the bodies have {total} cells together, more than the limit of "
                f"{MAX_CELLS_PER_BODY}",
                f"{len(bodies)} bodies",
            )
        _set(self, "bodies", tuple(bodies))
        by_name = {b.name: b for b in bodies}
        _set(self, "contacts", _check_contacts(self.contacts, by_name, bodies[0].dim))
        if self.base_dir is not None and not isinstance(self.base_dir, Path):
            _set(self, "base_dir", Path(self.base_dir))
        _set(self, "name", check_str(self.name, "name"))

    @property
    def dim(self) -> int:
        """Spatial dimension shared by all bodies."""
        return self.bodies[0].dim

    def body(self, name: str) -> BodySpec:
        """The body called ``name``."""
        for b in self.bodies:
            if b.name == name:
                return b
        known = [b.name for b in self.bodies]
        raise ScenarioError("body", f"no body named {name!r}{did_you_mean(name, known)}")


__all__ = [
    "GENERATOR_SETS",
    "MAX_CELLS_PER_BODY",
    "MESH_SPEC_TYPES",
    "BodySpec",
    "BoxMeshSpec",
    "ContactMethod",
    "ContactSpec",
    "FactorPrecisionChoice",
    "FileMeshSpec",
    "HollowTorusMeshSpec",
    "ImpactTreatment",
    "IntegratorKind",
    "LinearSolverChoice",
    "MassKind",
    "MaterialModel",
    "MaterialSpec",
    "MeshGenerator",
    "MeshSpec",
    "PrescribedMotionSpec",
    "RectangleMeshSpec",
    "RingMeshSpec",
    "Scenario",
    "SimulationSpec",
    "SolverSpec",
    "TractionSpec",
]
