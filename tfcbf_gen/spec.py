"""Reading and checking a spec file (TOML) into an immutable :class:`Spec`.

Every problem raises :class:`~tfcbf_gen.errors.SpecError` naming the TOML path
(``agents[1].x0``) and what is wrong.  The format is documented in the README and in
``specs/paper_example.toml``; unknown keys are refused so that typos do not pass silently.
"""

from __future__ import annotations

import hashlib
import math
import re
import tomllib
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any

import numpy as np

from . import models
from .errors import Location, SpecError
from .expr import Curvature, Scope, analyse
from .models import Model
from .parser import parse_expr, parse_task
from .printer import to_text
from .syntax import RESERVED, AgentRef, BinOp, Predicate, Task, Until

MAX_FILE_BYTES = 1 << 20
SPEC_NAME = re.compile(r"[a-z][a-z0-9_]{0,31}")
IDENT = re.compile(r"[A-Za-z_][A-Za-z0-9_]{0,31}")
C_KEYWORDS = frozenset("""auto break case char const continue default do double else enum
    extern float for goto if inline int long register restrict return short signed sizeof
    static struct switch typedef union unsigned void volatile while _Bool _Complex
    _Imaginary bool true false NULL main""".split())


# ---------------------------------------------------------------------------- data model


@dataclass(frozen=True)
class Tuning:
    """Controller tuning of one agent (``[defaults]``, overridable per agent)."""

    alpha: float = 1.0
    beta: float = 1.0
    mu: float = 4.0
    eta: float = 5.0
    c_tilde: float = 1.0
    delta: float | None = None  # None: "auto", estimated by [analysis].delta_method
    slack_weight: float = 1e6
    input_weight: tuple[float, ...] | float = 1.0


@dataclass(frozen=True)
class BarrierOptions:
    """Construction choices of Step A (theory.md §1.6), overridable per agent."""

    gamma: str = "exponential"  # "exponential" | "linear"
    init: str = "fixed_time"  # "fixed_time" | "lindemann"
    gamma_inf_fraction: float = 0.5  # gamma_inf = fraction * r_j
    gamma0_fraction: float = -1.0  # fixed_time: gamma_0 = fraction * r_j
    lindemann_margin: float = 0.1  # lindemann: gamma_0 = h(x0) - ln(p)/eta - margin
    decay_factor: float = 1.05  # exponential: l = factor * (smallest l meeting the deadline)
    r_des: float = 0.0  # robustness target at t*: gamma_j(t*_j) >= r_des
    eventually_time: str | float = "mid"  # t* for F and U: "start" | "mid" | "end" | number
    deactivate_eventually: str = "end"  # "end" (the paper) | "tstar"
    predicate_form: str = "norm"  # "norm" | "squared"
    smoothing: float = 1e-9  # norm(e) is built as sqrt(|e|^2 + smoothing)


@dataclass(frozen=True)
class Analysis:
    delta_method: str = "trajectory"  # "fixed" | "analytic" | "sampled" | "trajectory"
    domain_lower: tuple[float, ...] = (-6.0, -6.0)
    domain_upper: tuple[float, ...] = (6.0, 6.0)
    samples: int = 4000  # sampled delta: Latin-hypercube samples per agent
    seed: int = 0
    k: float = 1.1  # the paper's free constant k_k > 1 (Lemma 1)
    target_factor: float = 1.1  # exact T is computed for the level target_factor * V*
    rho_grid: int = 61  # time points of the numerical rho-condition check
    delta_gradient: str = "full"  # "full" dH/dxbar (the paper) | "neighbours" block only


@dataclass(frozen=True)
class Coupling:
    model: str = "none"  # "none" | "repulsion"
    gain: float = 0.3
    sigma: float = 0.5


@dataclass(frozen=True)
class Agent:
    index: int
    name: str
    model: Model
    x0: tuple[float, ...]
    u_min: tuple[float, ...]  # -inf where unbounded
    u_max: tuple[float, ...]  # +inf where unbounded
    task: Task
    task_text: str
    tuning: Tuning
    barrier: BarrierOptions
    neighbours: tuple[str, ...]  # V_k in spec order (includes the agent itself)

    @property
    def input_weight(self) -> tuple[float, ...]:
        w = self.tuning.input_weight
        return tuple(w) if isinstance(w, tuple) else (float(w),) * self.model.m


@dataclass(frozen=True)
class Spec:
    name: str
    description: str
    horizon: float
    dt: float
    integrator: str
    constants: tuple[tuple[str, tuple[float, ...] | float], ...]
    agents: tuple[Agent, ...]
    coupling: Coupling
    analysis: Analysis
    source: str  # the file's text, for hashing and messages
    path: str

    def agent(self, name: str) -> Agent:
        for a in self.agents:
            if a.name == name:
                return a
        raise KeyError(name)

    @property
    def sha256(self) -> str:
        return hashlib.sha256(self.source.encode()).hexdigest()

    @property
    def steps(self) -> int:
        """Number of controller periods in the horizon."""
        return int(round(self.horizon / self.dt))


# ----------------------------------------------------------------------------- utilities


def _type_name(v: Any) -> str:
    return {bool: "a boolean", int: "an integer", float: "a number", str: "a string",
            list: "a list", dict: "a table"}.get(type(v), type(v).__name__)


def _number(v: Any, where: str) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise SpecError(where, f"expected a number, got {_type_name(v)}")
    if not math.isfinite(v):
        raise SpecError(where, f"expected a finite number, got {v}")
    return float(v)


def _positive(v: Any, where: str, strict: bool = True) -> float:
    x = _number(v, where)
    if (x <= 0) if strict else (x < 0):
        raise SpecError(where, f"must be {'> 0' if strict else '>= 0'}, got {x!r}")
    return x


def _numbers(v: Any, where: str, length: int | None = None) -> tuple[float, ...]:
    if not isinstance(v, list):
        raise SpecError(where, f"expected a list of numbers, got {_type_name(v)}")
    out = tuple(_number(x, f"{where}[{i}]") for i, x in enumerate(v))
    if length is not None and len(out) != length:
        raise SpecError(where, f"expected {length} numbers, got {len(out)}")
    return out


def _string(v: Any, where: str) -> str:
    if not isinstance(v, str):
        raise SpecError(where, f"expected a string, got {_type_name(v)}")
    return v


def _choice(v: Any, where: str, options: tuple[str, ...]) -> str:
    s = _string(v, where)
    if s not in options:
        raise SpecError(where, f"expected one of {', '.join(repr(o) for o in options)}, got {s!r}")
    return s


def _table(v: Any, where: str) -> dict:
    if not isinstance(v, dict):
        raise SpecError(where, f"expected a table, got {_type_name(v)}")
    return v


def _check_keys(table: dict, where: str, allowed) -> None:
    for key in table:
        if key not in allowed:
            near = ", ".join(sorted(allowed))
            raise SpecError(f"{where}.{key}" if where else key,
                            f"unknown key '{key}' (allowed here: {near})")


def _identifier(v: Any, where: str, what: str) -> str:
    s = _string(v, where)
    if not IDENT.fullmatch(s):
        raise SpecError(where, f"{what} {s!r} must be a C identifier: a letter or '_', then "
                               "letters, digits or '_', at most 32 characters")
    if s in RESERVED or s in C_KEYWORDS:
        raise SpecError(where, f"{what} {s!r} is a reserved word")
    return s


# -------------------------------------------------------------------------------- loading

_TUNING_KEYS = {f.name for f in fields(Tuning)}
_BARRIER_KEYS = {f.name for f in fields(BarrierOptions)}
_AGENT_KEYS = {"name", "model", "params", "x0", "u_min", "u_max", "task", "states", "inputs",
               "outputs", "f", "g"}
_TOP_KEYS = {"name", "description", "time", "defaults", "barrier", "analysis", "constants",
             "agents", "coupling"}


def load_spec(path: str | Path) -> Spec:
    """Read, parse and check the spec at ``path``."""
    path = Path(path)
    try:
        data = path.read_bytes() if path.stat().st_size <= MAX_FILE_BYTES else None
    except OSError as exc:
        raise SpecError("", f"cannot read the file: {exc.strerror or exc}") from None
    if data is None:
        raise SpecError("", f"the file is larger than {MAX_FILE_BYTES} bytes")
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise SpecError("", f"not UTF-8 text (byte {exc.start})") from None
    return parse_spec(text, str(path))


def parse_spec(text: str, path: str = "<string>") -> Spec:
    try:
        raw = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise SpecError("", f"invalid TOML: {exc}") from None
    except RecursionError:
        raise SpecError("", "invalid TOML: nested too deeply") from None
    _check_keys(raw, "", _TOP_KEYS)
    if "name" not in raw:
        raise SpecError("name", "missing: every spec needs a name (it becomes the C prefix)")
    name = _string(raw["name"], "name")
    if not SPEC_NAME.fullmatch(name) or name in C_KEYWORDS:
        raise SpecError("name", f"{name!r} must match [a-z][a-z0-9_]{{0,31}} and not be a C "
                                "keyword (it prefixes every generated C symbol and file)")
    description = _string(raw.get("description", ""), "description")
    horizon, dt, integrator = _time(_table(raw.get("time", {}), "time"))
    constants = _constants(_table(raw.get("constants", {}), "constants"))
    defaults_raw = _table(raw.get("defaults", {}), "defaults")
    _check_keys(defaults_raw, "defaults", _TUNING_KEYS)
    tuning = _tuning(defaults_raw, "defaults", Tuning())
    barrier_raw = _table(raw.get("barrier", {}), "barrier")
    _check_keys(barrier_raw, "barrier", _BARRIER_KEYS)
    barrier = _barrier(barrier_raw, "barrier", BarrierOptions())
    analysis = _analysis(_table(raw.get("analysis", {}), "analysis"))
    coupling = _coupling(_table(raw.get("coupling", {}), "coupling"))
    agents_raw = raw.get("agents")
    if not isinstance(agents_raw, list) or not agents_raw:
        raise SpecError("agents", "missing: declare at least one [[agents]] table")
    agents = _agents(agents_raw, constants, tuning, barrier, horizon, analysis)
    if coupling.model == "repulsion":
        sizes = {a.model.output_sizes().get("p") for a in agents}
        if len(sizes) != 1 or None in sizes:
            raise SpecError("coupling.model", "'repulsion' acts on positions: every agent needs "
                                              "an output 'p' of the same size")
    dims = {len(analysis.domain_lower)}
    for a in agents:
        if "p" in dict(a.model.outputs) and len(a.model.output_indices("p")) not in dims:
            raise SpecError("analysis.domain", f"the domain box has {dims.pop()} components but "
                                               f"agent '{a.name}' has a position p of size "
                                               f"{len(a.model.output_indices('p'))}")
    return Spec(name, description, horizon, dt, integrator, constants, agents, coupling,
                analysis, text, path)


def _time(t: dict) -> tuple[float, float, str]:
    _check_keys(t, "time", {"horizon", "dt", "integrator"})
    for key in ("horizon", "dt"):
        if key not in t:
            raise SpecError(f"time.{key}", "missing")
    horizon = _positive(t["horizon"], "time.horizon")
    dt = _positive(t["dt"], "time.dt")
    if dt > horizon:
        raise SpecError("time.dt", f"the period {dt} is longer than the horizon {horizon}")
    steps = horizon / dt
    if abs(steps - round(steps)) > 1e-9 * max(1.0, steps):
        raise SpecError("time.dt", f"the horizon {horizon} is not a whole number of periods "
                                   f"of {dt} s")
    if round(steps) > 10_000_000:
        raise SpecError("time.dt", f"{round(steps)} periods; the limit is 10,000,000")
    integrator = _choice(t.get("integrator", "rk4"), "time.integrator", ("rk4", "euler"))
    return horizon, dt, integrator


def _constants(c: dict) -> tuple:
    out = []
    for key in sorted(c):
        where = f"constants.{key}"
        _identifier(key, where, "constant name")
        v = c[key]
        out.append((key, _numbers(v, where) if isinstance(v, list) else _number(v, where)))
        if isinstance(v, list) and not v:
            raise SpecError(where, "an empty vector")
    return tuple(out)


def _tuning(t: dict, where: str, base: Tuning) -> Tuning:
    values = {f.name: getattr(base, f.name) for f in fields(Tuning)}
    for key, v in t.items():
        if key not in _TUNING_KEYS:
            continue
        w = f"{where}.{key}"
        if key == "mu":
            x = _number(v, w)
            if x <= 1:
                raise SpecError(w, f"mu must be > 1 (gamma_2 = 1 - 1/mu > 0), got {x!r}")
            values[key] = x
        elif key in ("alpha", "beta", "eta", "slack_weight"):
            values[key] = _positive(v, w)
        elif key == "c_tilde":
            values[key] = _positive(v, w, strict=False)
        elif key == "delta":
            if isinstance(v, str):
                _choice(v, w, ("auto",))
                values[key] = None
            else:
                values[key] = _positive(v, w, strict=False)
        elif key == "input_weight":
            if isinstance(v, list):
                ws = _numbers(v, w)
                for i, x in enumerate(ws):
                    _positive(x, f"{w}[{i}]")
                values[key] = ws
            else:
                values[key] = _positive(v, w)
    return Tuning(**values)


def _barrier(t: dict, where: str, base: BarrierOptions) -> BarrierOptions:
    values = {f.name: getattr(base, f.name) for f in fields(BarrierOptions)}
    choices = {"gamma": ("exponential", "linear"), "init": ("fixed_time", "lindemann"),
               "deactivate_eventually": ("end", "tstar"), "predicate_form": ("norm", "squared")}
    for key, v in t.items():
        if key not in _BARRIER_KEYS:
            continue
        w = f"{where}.{key}"
        if key in choices:
            values[key] = _choice(v, w, choices[key])
        elif key == "eventually_time":
            values[key] = (_choice(v, w, ("start", "mid", "end")) if isinstance(v, str)
                           else _positive(v, w, strict=False))
        elif key == "gamma_inf_fraction":
            x = _number(v, w)
            if not 0 < x < 1:
                raise SpecError(w, f"must lie in (0, 1) so that gamma_inf < r_j keeps C(t) "
                                   f"non-empty (theory.md §1.4 rule 3), got {x!r}")
            values[key] = x
        elif key == "gamma0_fraction":
            x = _number(v, w)
            if x >= 1:
                raise SpecError(w, f"must be < 1 (gamma_0 < r_j), got {x!r}")
            values[key] = x
        elif key == "decay_factor":
            x = _number(v, w)
            if x < 1:
                raise SpecError(w, f"must be >= 1 (a smaller decay misses the deadline), got {x!r}")
            values[key] = x
        elif key in ("lindemann_margin", "smoothing"):
            values[key] = _positive(v, w, strict=(key == "smoothing"))
        elif key == "r_des":
            values[key] = _positive(v, w, strict=False)
    return BarrierOptions(**values)


def _analysis(t: dict) -> Analysis:
    _check_keys(t, "analysis", {f.name for f in fields(Analysis)} - {"domain_lower",
                                                                      "domain_upper"} | {"domain"})
    a = Analysis()
    values = {f.name: getattr(a, f.name) for f in fields(Analysis)}
    if "delta_method" in t:
        values["delta_method"] = _choice(t["delta_method"], "analysis.delta_method",
                                         ("fixed", "analytic", "sampled", "trajectory"))
    if "delta_gradient" in t:
        values["delta_gradient"] = _choice(t["delta_gradient"], "analysis.delta_gradient",
                                           ("full", "neighbours"))
    if "domain" in t:
        d = _table(t["domain"], "analysis.domain")
        _check_keys(d, "analysis.domain", {"lower", "upper"})
        if "lower" not in d or "upper" not in d:
            raise SpecError("analysis.domain", "needs both 'lower' and 'upper'")
        lo = _numbers(d["lower"], "analysis.domain.lower")
        hi = _numbers(d["upper"], "analysis.domain.upper", len(lo))
        for i, (l, h) in enumerate(zip(lo, hi)):
            if not l < h:
                raise SpecError(f"analysis.domain.upper[{i}]", f"must exceed lower[{i}] = {l}")
        values["domain_lower"], values["domain_upper"] = lo, hi
    for key in ("samples", "seed", "rho_grid"):
        if key in t:
            v = t[key]
            if isinstance(v, bool) or not isinstance(v, int) or v < (0 if key == "seed" else 2):
                raise SpecError(f"analysis.{key}", f"expected a whole number >= "
                                                   f"{0 if key == 'seed' else 2}, got {v!r}")
            values[key] = v
    if "k" in t:
        x = _number(t["k"], "analysis.k")
        if x <= 1:
            raise SpecError("analysis.k", f"the paper's k_k must be > 1, got {x!r}")
        values["k"] = x
    if "target_factor" in t:
        x = _number(t["target_factor"], "analysis.target_factor")
        if x <= 1:
            raise SpecError("analysis.target_factor", f"must be > 1 (V* itself is reached only "
                                                      f"asymptotically), got {x!r}")
        values["target_factor"] = x
    return Analysis(**values)


def _coupling(t: dict) -> Coupling:
    _check_keys(t, "coupling", {"model", "gain", "sigma"})
    model = _choice(t.get("model", "none"), "coupling.model", ("none", "repulsion"))
    gain = _positive(t.get("gain", 0.3), "coupling.gain", strict=False)
    sigma = _positive(t.get("sigma", 0.5), "coupling.sigma")
    return Coupling(model, gain, sigma)


def _agents(raw: list, constants, tuning: Tuning, barrier: BarrierOptions, horizon: float,
            analysis: Analysis) -> tuple[Agent, ...]:
    names: list[str] = []
    tables = []
    const_names = {k for k, _ in constants}
    for i, a in enumerate(raw):
        where = f"agents[{i}]"
        a = _table(a, where)
        _check_keys(a, where, _AGENT_KEYS | _TUNING_KEYS | _BARRIER_KEYS)
        if "name" not in a:
            raise SpecError(f"{where}.name", "missing")
        name = _identifier(a["name"], f"{where}.name", "agent name")
        if name in names:
            raise SpecError(f"{where}.name", f"agent name {name!r} is used twice")
        if name in const_names:
            raise SpecError(f"{where}.name", f"{name!r} is also the name of a constant")
        names.append(name)
        tables.append(a)
    built = [_model(a, f"agents[{i}]", constants) for i, a in enumerate(tables)]
    outputs = {n: m.output_sizes() for n, m in zip(names, built)}
    agents = []
    for i, (a, name, model) in enumerate(zip(tables, names, built)):
        where = f"agents[{i}]"
        if "x0" not in a:
            raise SpecError(f"{where}.x0", "missing: the initial state")
        x0 = _numbers(a["x0"], f"{where}.x0", model.n)
        t = _tuning(a, where, tuning)
        if isinstance(t.input_weight, tuple) and len(t.input_weight) != model.m:
            raise SpecError(f"{where}.input_weight", f"expected {model.m} weights (one per "
                                                     f"input), got {len(t.input_weight)}")
        u_min, u_max = _bounds(a, where, model.m)
        b = _barrier(a, where, barrier)
        task, text, deps = _task(a, where, name, constants, outputs, horizon)
        if isinstance(b.eventually_time, float):
            _check_tstar(task, b.eventually_time, f"{where}.eventually_time")
        neighbours = tuple(n for n in names if n in deps or n == name)
        _check_full_row_rank(model, x0, analysis, where)
        agents.append(Agent(i, name, model, x0, u_min, u_max, task, text, t, b, neighbours))
    return tuple(agents)


def _bounds(a: dict, where: str, m: int) -> tuple[tuple[float, ...], tuple[float, ...]]:
    def side(key: str, sign: float) -> tuple[float, ...] | None:
        if key not in a:
            return None
        v = a[key]
        w = f"{where}.{key}"
        return _numbers(v, w, m) if isinstance(v, list) else (_number(v, w),) * m

    lo, hi = side("u_min", -1.0), side("u_max", 1.0)
    if hi is not None and lo is None and not isinstance(a["u_max"], list):
        if hi[0] <= 0:
            raise SpecError(f"{where}.u_max", f"a scalar u_max bounds |u_i| and must be > 0, "
                                              f"got {hi[0]!r}")
        lo = tuple(-x for x in hi)
    lo = lo or (-math.inf,) * m
    hi = hi or (math.inf,) * m
    for i, (l, h) in enumerate(zip(lo, hi)):
        if l > h:
            raise SpecError(f"{where}.u_max", f"u_max[{i}] = {h} is below u_min[{i}] = {l}")
    return lo, hi


def _model(a: dict, where: str, constants) -> Model:
    kind = _choice(a.get("model", ""), f"{where}.model",
                   ("omnidirectional", "single_integrator", "custom"))
    params = _table(a.get("params", {}), f"{where}.params")
    if kind != "custom":
        for key in ("states", "inputs", "outputs", "f", "g"):
            if key in a:
                raise SpecError(f"{where}.{key}", f"only a 'custom' model takes '{key}'")
        return _builtin(kind, params, f"{where}.params")
    return _custom_model(a, where, params, constants)


def _builtin(kind: str, params: dict, where: str) -> Model:
    expected = models.BUILTIN_PARAMS[kind]
    _check_keys(params, where, set(expected))
    values = {}
    for key in expected:
        if key not in params:
            raise SpecError(f"{where}.{key}", f"missing: the {kind} model needs "
                                              f"{', '.join(expected)}")
        values[key] = _positive(params[key], f"{where}.{key}")
    if kind == "single_integrator":
        dim = params["dim"]
        if isinstance(dim, bool) or not isinstance(dim, int) or not 1 <= dim <= 64:
            raise SpecError(f"{where}.dim", f"expected a whole number from 1 to 64, got {dim!r}")
    return models.builtin(kind, values)


def _name_list(v: Any, where: str, what: str) -> tuple[str, ...]:
    if not isinstance(v, list) or not v:
        raise SpecError(where, f"expected a non-empty list of {what} names")
    out = tuple(_identifier(s, f"{where}[{i}]", f"{what} name") for i, s in enumerate(v))
    if len(set(out)) != len(out):
        raise SpecError(where, f"{what} names must be distinct")
    return out


def _custom_model(a: dict, where: str, params: dict, constants) -> Model:
    for key in ("states", "inputs", "f", "g"):
        if key not in a:
            raise SpecError(f"{where}.{key}", "missing: a custom model needs states, inputs, f, g")
    states = _name_list(a["states"], f"{where}.states", "state")
    inputs = _name_list(a["inputs"], f"{where}.inputs", "input")
    if set(states) & set(inputs):
        raise SpecError(f"{where}.inputs", "a name is both a state and an input")
    pvals = tuple(sorted((_identifier(k, f"{where}.params.{k}", "parameter name"),
                          _number(v, f"{where}.params.{k}")) for k, v in params.items()))
    outputs_raw = _table(a.get("outputs", {}), f"{where}.outputs")
    outputs = []
    for key in sorted(outputs_raw):
        w = f"{where}.outputs.{key}"
        _identifier(key, w, "output name")
        if key == "x":
            raise SpecError(w, "'x' is the whole state; choose another output name")
        v = outputs_raw[key]
        comps = [v] if isinstance(v, str) else v
        if not isinstance(comps, list) or not comps:
            raise SpecError(w, "expected a state name or a list of state names")
        idx = []
        for j, s in enumerate(comps):
            if s not in states:
                raise SpecError(f"{w}[{j}]", f"{s!r} is not a state of this model "
                                             f"(states: {', '.join(states)})")
            idx.append(states.index(s))
        outputs.append((key, tuple(idx)))
    n, m = len(states), len(inputs)
    scope_consts = {k: np.asarray(v, dtype=float) for k, v in constants}
    scope_consts.update({k: np.asarray(v) for k, v in pvals})

    def expression(text: Any, w: str):
        s = _string(text, w)
        node = parse_expr(s, w)
        scope = Scope(w, s, constants=scope_consts, variables={x: 0 for x in states})
        try:
            info = analyse(node, scope)
        except SpecError as exc:
            for u in inputs:
                if re.search(rf"\b{re.escape(u)}\b", s):
                    raise SpecError(w, f"'{u}' is an input: the model is control-affine, inputs "
                                       "enter only through g") from None
            raise exc
        if info.shape != 0:
            raise SpecError(w, "each entry of f and g must be a scalar expression")
        return node

    f_raw = a["f"]
    if not isinstance(f_raw, list) or len(f_raw) != n:
        raise SpecError(f"{where}.f", f"expected a list of {n} expressions (one per state)")
    f = tuple(expression(e, f"{where}.f[{i}]") for i, e in enumerate(f_raw))
    g_raw = a["g"]
    if not isinstance(g_raw, list) or len(g_raw) != n:
        raise SpecError(f"{where}.g", f"expected {n} rows (one per state) of {m} expressions")
    g = []
    for i, row in enumerate(g_raw):
        if not isinstance(row, list) or len(row) != m:
            raise SpecError(f"{where}.g[{i}]", f"expected a row of {m} expressions (one per input)")
        g.append(tuple(expression(e, f"{where}.g[{i}][{j}]") for j, e in enumerate(row)))
    return Model("custom", states, inputs, tuple(outputs), pvals, f, tuple(g), tuple(constants))


def predicate_function(pred: Predicate):
    """``h`` with ``pred <=> h >= 0``: ``rhs - lhs`` for ``<=``, ``lhs - rhs`` for ``>=``."""
    if pred.op == "<=":
        return BinOp("-", pred.rhs, pred.lhs, pred.span)
    return BinOp("-", pred.lhs, pred.rhs, pred.span)


def operator_psis(op):
    return (op.left, op.right) if isinstance(op, Until) else (op.psi,)


def _task(a: dict, where: str, me: str, constants, outputs, horizon: float):
    w = f"{where}.task"
    if "task" not in a:
        raise SpecError(w, "missing: every agent needs one STL task")
    text = _string(a["task"], w)
    task = parse_task(text, w)
    scope = Scope(w, text, constants={k: np.asarray(v, dtype=float) for k, v in constants},
                  agents=outputs)
    deps: set[str] = set()
    for op in task.operators:
        iv = op.interval
        loc = Location(w, text, *iv.span)
        if not 0 <= iv.a <= iv.b:
            raise SpecError(loc, f"the interval [{iv.a:g},{iv.b:g}] needs 0 <= a <= b")
        if iv.b > horizon:
            raise SpecError(loc, f"the interval ends at {iv.b:g}, after the horizon {horizon:g}")
        for psi in operator_psis(op):
            for pred in psi:
                deps |= _check_predicate(pred, scope)
    if me not in deps:
        raise SpecError(w, f"the task of agent '{me}' does not depend on its own state, so its "
                           f"controller cannot influence it; mention {me}.p or {me}.x")
    return task, text, deps


def _check_predicate(pred: Predicate, scope: Scope) -> set[str]:
    for side in (pred.lhs, pred.rhs):
        if analyse(side, scope).shape != 0:
            raise scope.error(side, "a predicate compares two scalars; this side is a vector "
                                    "(use norm(...), a component [i], or dot(...))")
    h = predicate_function(pred)
    info = analyse(h, scope)
    if not info.agents:
        raise scope.error(pred, "the predicate does not depend on any agent's state")
    if not info.curvature.is_concave:
        raise scope.error(pred, f"the predicate function h = {to_text(h)} is "
                                f"{info.curvature.value}, not concave; the barrier construction "
                                "needs concave predicate functions (the paper's Assumption 2). "
                                + _concavity_hint(pred, info.curvature))
    return set(info.agents)


def _concavity_hint(pred: Predicate, curv: Curvature) -> str:
    if curv is Curvature.CONVEX:
        return ("For example norm(e) >= c describes the outside of a ball, which is not convex; "
                "keep such constraints out of tasks (collision avoidance belongs in the plant "
                "coupling or a separate barrier).")
    return "Rewrite it with affine terms, norm(affine) <= c, or sqrt/log of concave terms."


def _check_tstar(task: Task, tstar: float, where: str) -> None:
    from .syntax import Eventually
    for op in task.operators:
        if isinstance(op, (Eventually, Until)) and not op.interval.a <= tstar <= op.interval.b:
            raise SpecError(where, f"t* = {tstar:g} lies outside [{op.interval.a:g},"
                                   f"{op.interval.b:g}] of {to_text(op)}")


def _check_full_row_rank(model: Model, x0, analysis: Analysis, where: str) -> None:
    """The paper's Assumption 4: g_k has full row rank, at x0 and on random states."""
    if model.kind != "custom":
        return  # built-ins: g is invertible (omni: det != 0 for R, L > 0) or the identity
    import casadi as ca
    x = ca.SX.sym("x", model.n)
    f, g = model.dynamics(x)
    fn = ca.Function("g", [x], [g])
    rng = np.random.default_rng(0)
    points = [np.asarray(x0)] + [np.asarray(x0) + rng.normal(scale=1.0, size=model.n)
                                 for _ in range(16)]
    for p in points:
        G = np.asarray(fn(p), dtype=float).reshape(model.n, model.m)
        if not np.all(np.isfinite(G)):
            raise SpecError(f"{where}.g", f"g is not finite at x = {p.tolist()}")
        if np.linalg.matrix_rank(G) < model.n:
            at = "x0" if p is points[0] else f"x = {np.round(p, 3).tolist()}"
            raise SpecError(f"{where}.g", f"g does not have full row rank at {at} (the paper's "
                                          f"Assumption 4: dH/dx g = 0 only where dH/dx = 0); "
                                          f"it needs at least as many inputs as states")
