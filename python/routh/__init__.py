"""routh: the reduced mechanics of planar robots, from model files.

``routh.load`` checks a model file (the language of ``models/README.md``)
and returns a :class:`Model`: its derived objects as the command line's
JSON (``Model.derive``) or as SymPy matrices (``Model.sympy``), simulations
as NumPy arrays (``Model.simulate``), and its right-hand side, connections
and curvature evaluated at many points at once.

Everything is computed by routh's library, the same code as the ``routh``
command line: ``m.derive()`` is ``routh derive --format json``, and
``m.simulate(...)`` is ``routh simulate``'s CSV, column for column.

>>> import routh
>>> m = routh.load("models/chaplygin_beanie.model", params={"m": 2.0})
>>> m.shape
['phi']
"""

from __future__ import annotations

import inspect
import json
import os
from typing import Any, Callable, Dict, Iterable, List, Mapping, Optional, Sequence, Tuple, Union

import numpy as np

from . import _routh
from ._errors import ModelError, RouthError, SettingError, SimulationError

__all__ = [
    "load",
    "Model",
    "Run",
    "to_sympy",
    "sympy_text",
    "RouthError",
    "ModelError",
    "SettingError",
    "SimulationError",
]

__version__ = "0.1.0"

#: An input's value: an expression in routh's syntax (``"cos(2*t)"``), a
#: number, or a Python callable ``f(t)`` or ``f(t, x)`` (``x`` the reduced
#: state, laid out as :attr:`Model.state`) returning a float.
InputLaw = Union[str, float, int, Callable[..., float]]


def load(path: Union[str, "os.PathLike[str]"], params: Optional[Mapping[str, float]] = None) -> "Model":
    """Load and check a model file, with parameter values.

    ``params`` maps parameter names to values; they replace the file's
    defaults in everything the model computes (``derive()["parameters"]``,
    ``simulate``, ``rhs``, …).

    Raises :class:`ModelError` (``.line``, ``.column``, ``.file``) for a
    file that does not check, and :class:`SettingError` for an unknown
    parameter.
    """
    pairs = [(str(k), _number("params", k, v)) for k, v in (params or {}).items()]
    return Model(_routh.load(os.fspath(path), pairs))


def sympy_text(expr: str) -> str:
    """An expression in routh's syntax as text SymPy parses exactly.

    ``phi'`` becomes ``phi_d`` (``phi''``: ``phi_dd``), ``^`` becomes
    ``**``, ``abs`` ``Abs``, and a name SymPy would read as one of its own
    objects (``beta``, ``E``, ``I``, ``gamma``) becomes ``Symbol('beta')``.
    The same text as ``routh simplify EXPR --format sympy``.
    """
    return _routh.sympy_text(expr)


def to_sympy(expr: str) -> Any:
    """An expression in routh's syntax as a SymPy expression (exactly:
    rationals stay rational)."""
    import sympy

    return sympy.sympify(_routh.sympy_text(expr))


def _number(what: str, name: Any, value: Any) -> float:
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise SettingError(f"{what}: `{name}` = {value!r} is not a number") from None
    if not np.isfinite(x):
        raise SettingError(f"{what}: `{name}` = {value!r} is not a finite number")
    return x


def _setting(what: str, name: str, value: Any) -> str:
    """``NAME=VALUE`` as the command line writes it: numbers in full
    precision (``repr`` round-trips), strings as expressions."""
    if isinstance(value, str):
        return f"{name}={value}"
    return f"{name}={_number(what, name, value)!r}"


def _takes_state(f: Callable[..., Any]) -> bool:
    """Whether a law is ``f(t, x)`` (two required positional arguments,
    or ``*args``) rather than ``f(t)``."""
    try:
        sig = inspect.signature(f)
    except (TypeError, ValueError):
        return False
    required = 0
    for p in sig.parameters.values():
        if p.kind == p.VAR_POSITIONAL:
            return True
        if p.kind in (p.POSITIONAL_ONLY, p.POSITIONAL_OR_KEYWORD) and p.default is p.empty:
            required += 1
    return required >= 2


def _sympy_tree(value: Any) -> Any:
    """The JSON's expressions as SymPy: a string is an expression, a list
    of lists of strings a matrix, a list of strings a column."""
    import sympy

    if isinstance(value, str):
        return to_sympy(value)
    if isinstance(value, list):
        if value and all(isinstance(row, list) for row in value):
            return sympy.Matrix([[_sympy_tree(x) for x in row] for row in value])
        if all(isinstance(x, (str, int, float)) for x in value):
            return sympy.Matrix([_sympy_tree(x) for x in value])
        return [_sympy_tree(x) for x in value]
    if isinstance(value, dict):
        return {k: _sympy_tree(v) for k, v in value.items()}
    if isinstance(value, bool) or value is None:
        return value
    if isinstance(value, int):
        return sympy.Integer(value)
    if isinstance(value, float):
        return sympy.Float(value)
    return value


class Run(dict):
    """A simulation: a ``dict`` from column name (``"t"``, ``"x"``,
    ``"phi'"``, ``"p_1"``, outputs) to a NumPy array, the same columns as
    ``routh simulate``'s CSV.

    ``columns`` is their order, ``table`` the samples as one (samples,
    columns) array, ``notes`` what the command line notes on standard
    error (inputs held at zero, velocities solved from the constraints or
    left free), ``stats`` the solver's counts, and ``state`` the reduced
    state of the model as simulated (what a law ``f(t, x)`` receives as
    ``x``).
    """

    columns: List[str]
    table: np.ndarray
    notes: List[str]
    stats: Dict[str, Any]
    state: List[str]

    def __init__(self, columns: List[str], table: np.ndarray, notes: List[str], stats: Dict[str, Any]):
        super().__init__((c, np.ascontiguousarray(table[:, i])) for i, c in enumerate(columns))
        self.columns = columns
        self.table = table
        self.notes = notes
        self.state = stats.pop("state")
        self.stats = stats

    def __repr__(self) -> str:
        return f"Run({len(self.table)} samples of {', '.join(self.columns)})"


class Model:
    """A checked model file (see :func:`load`)."""

    def __init__(self, native: "_routh.Model"):
        self._m = native

    # ----- names ---------------------------------------------------------

    @property
    def name(self) -> str:
        """The model's name."""
        return self._m.name

    @property
    def path(self) -> str:
        """The model file."""
        return self._m.path

    @property
    def group(self) -> str:
        """The symmetry group: ``"SE2"``, ``"SO2"``, ``"R1"``, …"""
        return self._m.group

    @property
    def group_coordinates(self) -> List[str]:
        """The group coordinates (``["x", "y", "theta"]`` for SE(2))."""
        return self._m.group_coordinates

    @property
    def shape(self) -> List[str]:
        """The shape coordinates."""
        return self._m.shape

    @property
    def coordinates(self) -> List[str]:
        """The configuration coordinates: group, then shape."""
        return self._m.coordinates

    @property
    def state(self) -> List[str]:
        """The reduced state, in the order of ``rhs``'s ``x``."""
        return self._m.state

    @property
    def inputs(self) -> List[str]:
        """The free inputs (``u_phi``, ``tau_phi``), in the order of
        ``rhs``'s ``u``."""
        return self._m.inputs

    @property
    def parameters(self) -> Dict[str, float]:
        """The parameters and their values (defaults, or ``load``'s)."""
        return dict(self._m.parameters)

    @property
    def outputs(self) -> List[str]:
        """The model's named outputs."""
        return self._m.outputs

    @property
    def case(self) -> str:
        """The case of the thesis's Table 1 (``"general principal bundle"``, …)."""
        return self._m.case

    def __repr__(self) -> str:
        return f"<routh.Model {self.name}: {self.group} × ({', '.join(self.shape)})>"

    # ----- derivation ----------------------------------------------------

    def derive(self, full: bool = False, at: Optional[Mapping[str, float]] = None) -> Dict[str, Any]:
        """The reduction, as ``routh derive --format json`` prints it: a
        ``dict`` with the same layout and values (``docs/schema/``).

        ``full=True`` derives every connection in closed form (``--full``);
        ``at={"phi": 0.3}`` evaluates the objects of the shape alone there
        (``--at``): they become numbers.
        """
        point = [(str(k), _number("at", k, v)) for k, v in (at or {}).items()]
        return json.loads(self._m.derive_json(full, point))

    def sympy(self, name: str, full: bool = False) -> Any:
        """An object of the report as SymPy: a ``sympy.Matrix`` for
        matrices (``locked_inertia``, ``mechanical_connection``, …) and
        vectors (``body_momentum``, ``rhs``), an expression for scalars
        (``reduced_lagrangian``), a ``dict`` for ``curvature`` (by
        connection, then by shape pair) and ``singular_set``.

        ``name`` is a key of ``derive()["objects"]``, or ``rhs``, ``state``
        or ``inputs`` (the equations), or ``implicit`` (the defining
        systems ``M X = R`` of implicit objects, each with ``matrix``,
        ``rhs`` and ``unknowns`` as matrices; their solution is
        ``matrix.LUsolve(rhs)``). ``full=True`` derives closed forms
        instead of implicit ones. Velocities are spelled ``phi_d``.
        """
        doc = self.derive(full=full)
        objects = doc["objects"]
        equations = doc["equations"]
        if name in objects:
            value = objects[name]
        elif name in equations:
            value = equations[name]
        elif name == "implicit":
            value = doc.get("implicit", [])
        else:
            known = sorted(list(objects) + list(equations) + ["implicit"])
            raise SettingError(f"the report has no object `{name}` (its objects: {', '.join(known)})")
        if value is None:
            raise SettingError(f"model `{self.name}` has no {name.replace('_', ' ')}")
        return _sympy_tree(value)

    # ----- simulation ----------------------------------------------------

    def simulate(
        self,
        t_end: float = 10.0,
        inputs: Optional[Mapping[str, InputLaw]] = None,
        init: Optional[Mapping[str, Union[float, str]]] = None,
        samples: int = 201,
        solver: str = "dopri5",
        rtol: float = 1e-8,
        atol: float = 1e-10,
        step: Optional[float] = None,
    ) -> Run:
        """Integrate the reduced equations, as ``routh simulate`` does.

        ``inputs`` drives shape coordinates: keys ``"phi'"`` (velocity),
        ``"phi''"`` (acceleration) or ``"tau_phi"`` (torque); values are
        expressions in ``t``, the coordinates, velocities and parameters
        (checked like a model file's laws), numbers, or Python callables
        ``f(t)`` or ``f(t, x)`` returning a float, called at every
        right-hand side evaluation (0.4 to 1 µs each; see
        ``docs/python.md``). ``x`` is the reduced state of the model as
        simulated, a NumPy array laid out as ``Run.state``: that is
        :attr:`state`, except that an input which drives a coordinate in
        acceleration or torque where the file drove it in velocity adds
        that coordinate's velocity (``phi'``) at the end.

        ``init`` sets coordinates (``"phi": 0.3``), velocities (``"x'":
        1.0``) and momenta (``"p_1": 2.0``); group velocities not given
        follow from the constraints, as on the command line, and
        ``Run.notes`` says which.

        Raises :class:`SettingError` for bad settings (also a
        ``ValueError``) and :class:`SimulationError` for a failed run (a
        callable's own exception is raised as it is).
        """
        written: List[str] = []
        external: List[str] = []
        laws: List[Tuple[Callable[..., float], bool]] = []
        for key, law in (inputs or {}).items():
            key = str(key)
            if callable(law):
                external.append(key)
                laws.append((law, _takes_state(law)))
            else:
                written.append(_setting("inputs", key, law))
        settings = [_setting("init", str(k), v) for k, v in (init or {}).items()]
        if isinstance(samples, bool) or not isinstance(samples, (int, np.integer)) or samples < 1:
            raise SettingError(f"samples = {samples!r}: a positive whole number of samples")
        columns, table, notes, stats = self._m.simulate(
            _number("simulate", "t_end", t_end),
            int(samples),
            settings,
            written,
            external,
            laws,
            str(solver),
            _number("simulate", "rtol", rtol),
            _number("simulate", "atol", atol),
            None if step is None else _number("simulate", "step", step),
        )
        return Run(columns, table, notes, stats)

    # ----- evaluation ----------------------------------------------------

    def rhs(self, t: Union[float, Sequence[float], np.ndarray], x: Any, u: Any = None) -> np.ndarray:
        """The reduced equations' right-hand side ``dx/dt``.

        ``x`` is one state (n,) or k states (k, n), laid out as
        :attr:`state`; ``u`` the inputs likewise (default zero); ``t`` a
        number or k times. The result has ``x``'s shape.
        """
        xa = np.asarray(x, dtype=float)
        one = xa.ndim == 1
        x2 = np.atleast_2d(xa)
        k = x2.shape[0]
        if u is None:
            u2 = np.zeros((k, len(self.inputs)))
        else:
            u2 = np.atleast_2d(np.asarray(u, dtype=float))
            if u2.shape[0] == 1 and k > 1:
                u2 = np.repeat(u2, k, axis=0)
        ta = np.asarray(t, dtype=float)
        t1 = np.full(k, float(ta)) if ta.ndim == 0 else ta.reshape(-1)
        out = self._m.rhs(np.ascontiguousarray(t1), np.ascontiguousarray(x2), np.ascontiguousarray(u2))
        return out[0] if one else out

    def connection(self, r: Any, kind: Optional[str] = None) -> np.ndarray:
        """A connection's matrix at shape ``r``: (group, shape) for one
        point (shape,), (k, group, shape) for k points (k, shape).

        ``kind`` is ``"mechanical"``, ``"stokes"`` or ``"nonholonomic"``
        (``"kinematic"``); by default the one that governs the model's
        motion, as ``routh curvature`` chooses it.
        """
        ra = np.asarray(r, dtype=float)
        one = ra.ndim <= 1
        out = self._m.connection(np.ascontiguousarray(np.atleast_2d(ra.reshape(-1) if one else ra)), kind)
        return out[0] if one else out

    def metric(self, r: Any, kind: Optional[str] = None) -> np.ndarray:
        """The shape metric along a connection at shape ``r``: (shape,
        shape) for one point, (k, shape, shape) for k points. It is the
        dissipation metric ``[-A; I]^T (d^2 R) [-A; I]`` of a drag-dominated
        model (``r'^T M r'`` is the power a horizontal shape motion costs)
        and the kinetic one of an inertial model, as ``routh derive``
        reports it; ``kind`` as in :meth:`connection`.
        """
        ra = np.asarray(r, dtype=float)
        one = ra.ndim <= 1
        out = self._m.metric(np.ascontiguousarray(np.atleast_2d(ra.reshape(-1) if one else ra)), kind)
        return out[0] if one else out

    def curvature(self, r: Any, kind: Optional[str] = None, pair: Tuple[int, int] = (0, 1)) -> np.ndarray:
        """The curvature ``DA(∂_i, ∂_j)`` of a connection (the
        height-function integrand) at shape ``r``: (group,) for one point,
        (k, group) for k points. ``pair`` picks ``(i, j)`` among the shape
        coordinates; ``kind`` as in :meth:`connection`.
        """
        ra = np.asarray(r, dtype=float)
        one = ra.ndim <= 1
        i, j = pair
        out = self._m.curvature(np.ascontiguousarray(np.atleast_2d(ra.reshape(-1) if one else ra)), int(i), int(j), kind)
        return out[0] if one else out
