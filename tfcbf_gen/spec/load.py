"""Reading and checking a spec file (TOML) into an immutable
:class:`~tfcbf_gen.spec.types.Spec`.

Every problem raises :class:`~tfcbf_gen.errors.SpecError` naming the TOML path
(``agents[1].x0``) and what is wrong.  The format is documented in docs/spec.md (every
section and key) and by example in ``specs/paper_example.toml``; unknown keys are refused so
that typos do not pass silently.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import fields
from pathlib import Path

from ..errors import SpecError, TfcbfError
from ..io.fsio import ReadError, read_bytes
from . import lookahead
from .model_table import check_full_row_rank, read_model
from .names import check_agent_name, check_agent_names, check_spec_name
from .safety_table import read_safety
from .tasks import check_tstar, operator_psis, read_task
from .types import (AUTO_BARRIER, AUTO_TUNING, POLICIES, Agent, Analysis, BarrierOptions,
                    Coupling, DesignTargets, Spec, Tuning)
from .validate import (RANGES, bounded, check_keys, choice, identifier, in_range, integer,
                       number, numbers, positive, string, table)

MAX_FILE_BYTES = 1 << 20
MAX_PERIODS = 10_000_000  # ~2.8 h of a 1 kHz loop; memory and time grow linearly

_TUNING_KEYS = {f.name for f in fields(Tuning)} - {"given"}
_BARRIER_KEYS = {f.name for f in fields(BarrierOptions)} - {"given"}
_AGENT_KEYS = {"name", "model", "params", "x0", "u_min", "u_max", "task", "states", "inputs",
               "outputs", "f", "g", "safety_kappa"}
_TOP_KEYS = {"name", "description", "time", "defaults", "barrier", "analysis", "constants",
             "agents", "coupling", "design", "safety"}


def load_spec(path: str | Path) -> Spec:
    """Read, parse and check the spec at ``path``."""
    path = Path(path)
    try:  # a regular file only, at most MAX_FILE_BYTES read whatever stat says
        data = read_bytes(path, MAX_FILE_BYTES, "file")
    except ReadError as exc:
        raise SpecError("", str(exc)) from None
    bom = 0
    if data.startswith(b"\xef\xbb\xbf"):
        data, bom = data[3:], 3  # a UTF-8 byte-order mark (some Windows editors write one)
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise _not_utf8(data, exc, bom) from None
    return parse_spec(text, str(path))


def _not_utf8(data: bytes, exc: UnicodeDecodeError, bom: int) -> SpecError:
    """Where the first byte that is not UTF-8 is: its line and column (in characters, as
    the TOML reader counts them) and its offset in the file (a byte-order mark included)."""
    line_start = data.rfind(b"\n", 0, exc.start) + 1
    line = data.count(b"\n", 0, exc.start) + 1
    column = len(data[line_start:exc.start].decode("utf-8")) + 1
    return SpecError(f"line {line}, column {column}",
                     f"not UTF-8 text (byte {exc.start + bom}): 0x{data[exc.start]:02x} is not "
                     "valid UTF-8 here; save the spec as UTF-8")


def parse_spec(text: str, path: str = "<string>") -> Spec:
    try:
        raw = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise SpecError("", f"invalid TOML: {exc}") from None
    except RecursionError:
        raise SpecError("", "invalid TOML: nested too deeply") from None
    check_keys(raw, "", _TOP_KEYS)
    if "name" not in raw:
        raise SpecError("name", "missing: every spec needs a name (it becomes the C prefix)")
    name = check_spec_name(string(raw["name"], "name"))
    description = string(raw.get("description", ""), "description")
    horizon, dt, integrator = _time(table(raw.get("time", {}), "time"))
    constants = _constants(table(raw.get("constants", {}), "constants"))
    defaults_raw = table(raw.get("defaults", {}), "defaults")
    check_keys(defaults_raw, "defaults", _TUNING_KEYS)
    tuning = _tuning(defaults_raw, "defaults", Tuning())
    barrier_raw = table(raw.get("barrier", {}), "barrier")
    check_keys(barrier_raw, "barrier", _BARRIER_KEYS)
    barrier = _barrier(barrier_raw, "barrier", BarrierOptions())
    analysis = _analysis(table(raw.get("analysis", {}), "analysis"))
    coupling = _coupling(table(raw.get("coupling", {}), "coupling"))
    targets = _design(table(raw.get("design", {}), "design"))
    agents_raw = raw.get("agents")
    if not isinstance(agents_raw, list) or not agents_raw:
        raise SpecError("agents", "missing: declare at least one [[agents]] table")
    agents = _agents(agents_raw, constants, tuning, barrier, horizon)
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
    agents = lookahead.apply(agents, constants, dt)
    safety = None
    if "safety" in raw:
        safety, agents = read_safety(raw["safety"], agents_raw, agents)
    return Spec(name, description, horizon, dt, integrator, constants, agents, coupling,
                analysis, text, path, targets, safety)


def _design(t: dict) -> DesignTargets:
    check_keys(t, "design", {"fixed_time", "residual", "policy"})
    values = {}
    if "policy" in t:
        values["policy"] = choice(t["policy"], "design.policy", POLICIES)
    for key in ("fixed_time", "residual"):
        if key in t and not (isinstance(t[key], str) and choice(t[key], f"design.{key}",
                                                                  ("auto",))):
            values[key] = in_range(positive(t[key], f"design.{key}"), key, f"design.{key}")
    return DesignTargets(**values)


def _time(t: dict) -> tuple[float, float, str]:
    check_keys(t, "time", {"horizon", "dt", "integrator"})
    for key in ("horizon", "dt"):
        if key not in t:
            raise SpecError(f"time.{key}", "missing")
    horizon = in_range(positive(t["horizon"], "time.horizon"), "horizon", "time.horizon")
    dt = positive(t["dt"], "time.dt")
    if dt > horizon:
        raise SpecError("time.dt", f"the period {dt} is longer than the horizon {horizon}")
    steps = horizon / dt
    if steps > MAX_PERIODS:  # also catches an overflow to inf
        raise SpecError("time.dt", f"{steps:.3g} periods; the limit is {MAX_PERIODS:,} "
                                   "(memory and run time grow with it)")
    if abs(steps - round(steps)) > 1e-9 * max(1.0, steps):
        raise SpecError("time.dt", f"the horizon {horizon} is not a whole number of periods "
                                   f"of {dt} s")
    in_range(dt, "dt", "time.dt")  # after the period count, which says more for a tiny dt
    integrator = choice(t.get("integrator", "rk4"), "time.integrator", ("rk4", "euler"))
    return horizon, dt, integrator


def _constants(c: dict) -> tuple:
    out = []
    for key in sorted(c):
        where = f"constants.{key}"
        identifier(key, where, "constant name")
        v = c[key]
        if isinstance(v, list):
            if not v:
                raise SpecError(where, "an empty vector")
            out.append((key, bounded(numbers(v, where), where)))
        else:
            out.append((key, in_range(number(v, where), "number", where)))
    return tuple(out)


def _overrides(t: dict, where: str, base, keys: set, auto: tuple, value):
    """``base`` (a Tuning or BarrierOptions) with the keys of ``t`` it knows overriding it:
    ``value(key, v, w)`` checks each; ``"auto"`` for a key in ``auto`` restores the default
    (the design step chooses it).  ``given`` records the keys the spec sets."""
    cls = type(base)
    values = {f.name: getattr(base, f.name) for f in fields(cls)}
    given = set(base.given)
    for key, v in t.items():
        if key not in keys:
            continue
        w = f"{where}.{key}"
        if key in auto and isinstance(v, str):
            choice(v, w, ("auto",))
            values[key] = getattr(cls(), key)  # the design step chooses it
            given.discard(key)
            continue
        given.add(key)
        values[key] = value(key, v, w)
    _check_ranges(values, t, where)
    values["given"] = frozenset(given)
    return cls(**values)


def _check_ranges(values: dict, t: dict, where: str) -> None:
    """Every number the table ``t`` gives, a scalar or each entry of a list, within
    validate.RANGES."""
    for key, v in values.items():
        if key in RANGES and key in t:
            w = f"{where}.{key}"
            for i, x in enumerate(v if isinstance(v, tuple) else (v,)):
                if isinstance(x, float):  # not "auto" (None) or a word ("mid")
                    in_range(x, key, f"{w}[{i}]" if isinstance(v, tuple) else w)


def _tuning(t: dict, where: str, base: Tuning) -> Tuning:
    return _overrides(t, where, base, _TUNING_KEYS, AUTO_TUNING, _tuning_value)


def _tuning_value(key: str, v, w: str):
    if key == "mu":
        x = number(v, w)
        if x not in RANGES["mu"]:
            raise SpecError(w, f"mu must lie in {RANGES['mu'].interval()} (gamma_2 = 1 - 1/mu "
                               f">= 1/6: closer to 1 the design's ultimate bound leaves double "
                               f"precision; beyond 100 both exponents are within 1 % of 1), "
                               f"got {x!r}")
        return x
    if key in ("alpha", "beta", "eta", "slack_weight"):
        return positive(v, w)
    if key in ("c_tilde", "delta"):
        return positive(v, w, strict=False)
    if key == "constraint":
        return choice(v, w, ("sampled", "continuous"))
    if key == "sampled_step":
        x = number(v, w)
        if not 0 < x <= 1:
            raise SpecError(w, f"must lie in (0, 1] (the fraction of the largest ascent of "
                               f"one period that the constraint may demand), got {x!r}")
        return x
    if key != "input_weight":
        raise TfcbfError(f"internal: no check for the tuning key {key!r}")
    if isinstance(v, list):
        ws = numbers(v, w)
        for i, x in enumerate(ws):
            positive(x, f"{w}[{i}]")
        return ws
    return positive(v, w)


_BARRIER_CHOICES = {"gamma": ("exponential", "linear"), "init": ("fixed_time", "lindemann"),
                    "deactivate_eventually": ("end", "tstar"),
                    "predicate_form": ("norm", "squared")}


def _barrier(t: dict, where: str, base: BarrierOptions) -> BarrierOptions:
    return _overrides(t, where, base, _BARRIER_KEYS, AUTO_BARRIER, _barrier_value)


def _barrier_value(key: str, v, w: str):
    if key in _BARRIER_CHOICES:
        return choice(v, w, _BARRIER_CHOICES[key])
    if key == "eventually_time":
        return (choice(v, w, ("start", "mid", "end")) if isinstance(v, str)
                else positive(v, w, strict=False))
    if key == "gamma_inf_fraction":
        x = number(v, w)
        if not 0 < x < 1:
            raise SpecError(w, f"must lie in (0, 1) so that gamma_inf < r_j keeps C(t) "
                               f"non-empty (docs/method.md §1.4 rule 3), got {x!r}")
        return x
    if key == "gamma0_fraction":
        x = number(v, w)
        if x >= 1:
            raise SpecError(w, f"must be < 1 (gamma_0 < r_j), got {x!r}")
        return x
    if key == "decay_factor":
        x = number(v, w)
        if x < 1:
            raise SpecError(w, f"must be >= 1 (a smaller decay misses the deadline), got {x!r}")
        return x
    if key in ("lindemann_margin", "smoothing"):
        return positive(v, w, strict=(key == "smoothing"))
    if key != "r_des":
        raise TfcbfError(f"internal: no check for the barrier key {key!r}")
    if isinstance(v, list):
        return tuple(positive(x, f"{w}[{i}]", strict=False) for i, x in enumerate(numbers(v, w)))
    return positive(v, w, strict=False)


def _analysis(t: dict) -> Analysis:
    check_keys(t, "analysis", {f.name for f in fields(Analysis)} - {"domain_lower",
                                                                      "domain_upper"} | {"domain"})
    a = Analysis()
    values = {f.name: getattr(a, f.name) for f in fields(Analysis)}
    if "delta_method" in t:
        values["delta_method"] = choice(t["delta_method"], "analysis.delta_method",
                                         ("fixed", "analytic", "sampled", "trajectory"))
    if "delta_gradient" in t:
        values["delta_gradient"] = choice(t["delta_gradient"], "analysis.delta_gradient",
                                           ("full", "neighbours"))
    if "domain" in t:
        d = table(t["domain"], "analysis.domain")
        check_keys(d, "analysis.domain", {"lower", "upper"})
        if "lower" not in d or "upper" not in d:
            raise SpecError("analysis.domain", "needs both 'lower' and 'upper'")
        lo = bounded(numbers(d["lower"], "analysis.domain.lower"), "analysis.domain.lower")
        hi = bounded(numbers(d["upper"], "analysis.domain.upper", len(lo)),
                     "analysis.domain.upper")
        for i, (l, h) in enumerate(zip(lo, hi)):
            if not l < h:
                raise SpecError(f"analysis.domain.upper[{i}]", f"must exceed lower[{i}] = {l}")
        values["domain_lower"], values["domain_upper"] = lo, hi
    # sampling and the time grid cost memory and solver time linearly (RANGES)
    for key in ("samples", "seed", "rho_grid"):
        if key in t:
            values[key] = integer(t[key], key, f"analysis.{key}")
    if "k" in t:
        x = number(t["k"], "analysis.k")
        if x <= 1:
            raise SpecError("analysis.k", f"the paper's k_k must be > 1, got {x!r}")
        values["k"] = in_range(x, "k", "analysis.k")
    if "target_factor" in t:
        x = number(t["target_factor"], "analysis.target_factor")
        if x <= 1:
            raise SpecError("analysis.target_factor", f"must be > 1 (V* itself is reached only "
                                                      f"asymptotically), got {x!r}")
        values["target_factor"] = in_range(x, "target_factor", "analysis.target_factor")
    return Analysis(**values)


def _coupling(t: dict) -> Coupling:
    check_keys(t, "coupling", {"model", "gain", "sigma"})
    model = choice(t.get("model", "none"), "coupling.model", ("none", "repulsion"))
    gain = in_range(positive(t.get("gain", 0.3), "coupling.gain", strict=False), "gain",
                    "coupling.gain")
    sigma = in_range(positive(t.get("sigma", 0.5), "coupling.sigma"), "sigma", "coupling.sigma")
    return Coupling(model, gain, sigma)


def _agents(raw: list, constants, tuning: Tuning, barrier: BarrierOptions,
            horizon: float) -> tuple[Agent, ...]:
    names: list[str] = []
    tables = []
    const_names = {k for k, _ in constants}
    for i, a in enumerate(raw):
        where = f"agents[{i}]"
        a = table(a, where)
        check_keys(a, where, _AGENT_KEYS | _TUNING_KEYS | _BARRIER_KEYS)
        if "name" not in a:
            raise SpecError(f"{where}.name", "missing")
        name = check_agent_name(a["name"], f"{where}.name")
        check_agent_names(names + [name], [f"agents[{j}].name" for j in range(i + 1)])
        if name in const_names:
            raise SpecError(f"{where}.name", f"{name!r} is also the name of a constant")
        names.append(name)
        tables.append(a)
    built = [read_model(a, f"agents[{i}]", constants) for i, a in enumerate(tables)]
    outputs = {n: m.output_sizes() for n, m in zip(names, built)}
    agents = []
    for i, (a, name, model) in enumerate(zip(tables, names, built)):
        where = f"agents[{i}]"
        if "x0" not in a:
            raise SpecError(f"{where}.x0", "missing: the initial state")
        x0 = bounded(numbers(a["x0"], f"{where}.x0", model.n), f"{where}.x0")
        t = _tuning(a, where, tuning)
        if isinstance(t.input_weight, tuple) and len(t.input_weight) != model.m:
            raise SpecError(f"{where}.input_weight", f"expected {model.m} weights (one per "
                                                     f"input), got {len(t.input_weight)}")
        u_min, u_max = _bounds(a, where, model.m)
        b = _barrier(a, where, barrier)
        task, text, deps = read_task(a, where, name, constants, outputs, horizon)
        if isinstance(b.eventually_time, float):
            check_tstar(task, b.eventually_time, f"{where}.eventually_time")
        if isinstance(b.r_des, tuple):
            count = sum(len(psi) for op in task.operators for psi in operator_psis(op))
            if len(b.r_des) != count:
                raise SpecError(f"{where}.r_des", f"expected one desired robustness per "
                                                  f"predicate of the task ({count}), got "
                                                  f"{len(b.r_des)}")
        neighbours = tuple(n for n in names if n in deps or n == name)
        agents.append(Agent(i, name, model, x0, u_min, u_max, task, text, t, b, neighbours))
    used = _outputs_used(agents)
    for a in agents:  # the paper's Assumption 4 on the states the tasks read
        rows = sorted({i for out in used.get(a.name, ()) for i in a.model.output_indices(out)})
        check_full_row_rank(a.model, a.x0, f"agents[{a.index}]", tuple(rows))
    return tuple(agents)


def _outputs_used(agents) -> dict[str, set[str]]:
    """Agent name -> the outputs any task reads of it (``x`` for the whole state)."""
    from ..lang.syntax import AgentRef, children
    used: dict[str, set[str]] = {}

    def walk(node):
        if isinstance(node, AgentRef):
            used.setdefault(node.agent, set()).add(node.output)
        for c in children(node):
            walk(c)

    for a in agents:
        walk(a.task)
    return used


def _bounds(a: dict, where: str, m: int) -> tuple[tuple[float, ...], tuple[float, ...]]:
    def side(key: str) -> tuple[float, ...] | None:
        if key not in a:
            return None
        v = a[key]
        w = f"{where}.{key}"
        return numbers(v, w, m) if isinstance(v, list) else (number(v, w),) * m

    lo, hi = side("u_min"), side("u_max")
    if hi is not None and lo is None and not isinstance(a["u_max"], list):
        if hi[0] <= 0:
            raise SpecError(f"{where}.u_max", f"a scalar u_max bounds |u_i| and must be > 0, "
                                              f"got {hi[0]!r}")
        lo = tuple(-x for x in hi)
    hi = bounded(hi, f"{where}.u_max") if hi else (math.inf,) * m
    lo = bounded(lo, f"{where}.u_min") if lo else (-math.inf,) * m
    for i, (l, h) in enumerate(zip(lo, hi)):
        if l > h:
            raise SpecError(f"{where}.u_max", f"u_max[{i}] = {h} is below u_min[{i}] = {l}")
    return lo, hi
