"""C build helpers shared by the tests: find a compiler, the warning flags, build objects
and shared libraries from the package's C runtime.

A missing compiler is an error (``CompilerNotFound``), never a skip: the C side is part of
the product, so a machine that cannot build it cannot pass the suite.
"""

from __future__ import annotations

import os
import shutil
import subprocess
from pathlib import Path

from tfcbf_gen.codegen import buildflags

ROOT = Path(__file__).resolve().parents[1]
RUNTIME_DIR = ROOT / "tfcbf_gen" / "codegen" / "runtime"

# The flags every runtime/generated C file must compile cleanly with.
WARNING_FLAGS = [
    "-std=c99",
    "-ffp-contract=off",
    "-Wall",
    "-Wextra",
    "-Wpedantic",
    "-Werror",
    "-Wconversion",
    "-Wshadow",
    "-Wdouble-promotion",
]

# Compilers tried, in order; $CC first when set.
_CANDIDATES = ("gcc", "clang", "cc")


class CompilerNotFound(RuntimeError):
    pass


class BuildError(RuntimeError):
    pass


def find_cc() -> str:
    """Path of the C compiler to use ($CC, else gcc, clang, cc); raises CompilerNotFound."""
    names = ([os.environ["CC"]] if os.environ.get("CC") else []) + list(_CANDIDATES)
    for name in names:
        path = shutil.which(name)
        if path:
            return path
    raise CompilerNotFound(
        f"no C compiler found (tried {', '.join(names)}); install gcc or clang — "
        "the C tests cannot run without one")


def all_compilers() -> list[str]:
    """Every distinct compiler among gcc/clang found on PATH (at least one, else raises)."""
    found = []
    for name in ("gcc", "clang"):
        path = shutil.which(name)
        if path and path not in found:
            found.append(path)
    if not found:
        found.append(find_cc())
    return found


def find_tool(name: str) -> str:
    path = shutil.which(name)
    if not path:
        raise CompilerNotFound(f"required tool {name!r} not found on PATH")
    return path


def _run(cmd: list[str]) -> None:
    proc = subprocess.run(cmd, capture_output=True, text=True)
    if proc.returncode != 0:
        raise BuildError(f"command failed ({proc.returncode}): {' '.join(cmd)}\n"
                         f"{proc.stdout}{proc.stderr}")
    if proc.stderr.strip():  # warnings are errors here, but be explicit about any output
        raise BuildError(f"compiler wrote diagnostics: {' '.join(cmd)}\n{proc.stderr}")


def _flags(defines, include_dirs, opt, extra) -> list[str]:
    flags = list(WARNING_FLAGS) + [opt]
    flags += [f"-D{d}" for d in defines]
    flags += [f"-I{d}" for d in [RUNTIME_DIR, *include_dirs]]
    return flags + list(extra)


def compile_object(source: Path, out: Path, *, cc: str | None = None, defines=(),
                   include_dirs=(), opt: str = "-O2", extra=()) -> Path:
    """Compile one C file to an object file with the warning flags."""
    cc = cc or find_cc()
    _run([cc, *_flags(defines, include_dirs, opt, extra), "-c", str(source), "-o", str(out)])
    return out


def build_shared(sources, out: Path, *, cc: str | None = None, defines=(), include_dirs=(),
                 opt: str = "-O2", extra=()) -> Path:
    """Build a shared library from C sources with the warning flags, -fPIC -shared."""
    cc = cc or find_cc()
    cmd = [cc, *_flags(defines, include_dirs, opt, extra), "-fPIC", "-shared",
           *[str(s) for s in sources], "-o", str(out), "-lm"]
    _run(cmd)
    return out


def undefined_symbols(obj: Path) -> list[str]:
    """Undefined symbols of an object file (``nm -u``)."""
    proc = subprocess.run([find_tool("nm"), "-u", str(obj)], capture_output=True, text=True,
                          check=True)
    return [line.split()[-1] for line in proc.stdout.splitlines() if line.strip()]


def runtime_sources(*names: str) -> list[Path]:
    return [RUNTIME_DIR / n for n in names]


# ------------------------------------------------------------------ generated folders

# Flags of the generated folders (tfcbf_gen.codegen.buildflags, rendered into their build files),
# plus -Werror.
STRICT_FLAGS = [*buildflags.STRICT, "-Werror"]
CASADI_FLAGS = [*buildflags.CASADI, "-Werror"]


def require_compiler(name: str) -> str:
    """Path of the compiler ``name`` (gcc, clang); raises CompilerNotFound with the command
    that installs it.  The generated C must build with every supported compiler."""
    path = shutil.which(name)
    if not path:
        raise CompilerNotFound(
            f"{name} not found on PATH: the generated C is tested with both gcc and clang; "
            f"install it with `apt-get install -y {name}` (this is a failure, not a skip)")
    return path


def run(cmd, *, cwd=None, env=None, quiet: bool = True) -> subprocess.CompletedProcess:
    """Run a build command; raises BuildError on failure (or, if ``quiet``, on any stderr)."""
    proc = subprocess.run([str(c) for c in cmd], capture_output=True, text=True, cwd=cwd,
                          env=env)
    if proc.returncode != 0 or (quiet and proc.stderr.strip()):
        raise BuildError(f"command failed ({proc.returncode}): {' '.join(map(str, cmd))}\n"
                         f"{proc.stdout}{proc.stderr}")
    return proc


def generated_sources(folder: Path, name: str) -> dict[str, list[Path]]:
    """The C files of a generated folder by role: ``controller`` (what firmware links),
    ``sim`` (team + plant) and which of them are CasADi's (``casadi``)."""
    folder = Path(folder)
    return {"controller": [folder / f"{name}.c", folder / "tfcbf_step.c",
                           folder / "tfcbf_qp.c", folder / "tfcbf_status.c",
                           folder / f"{name}_fns.c"],
            "sim": [folder / f"{name}_team.c", folder / f"{name}_plant.c"],
            "casadi": [folder / f"{name}_fns.c", folder / f"{name}_plant.c"]}


def compile_generated(folder: Path, name: str, out_dir: Path, *, cc: str, sources=None,
                      opt: str = "-O2", extra=(), tag: str = "") -> dict[str, Path]:
    """Compile C files of a generated folder (default: all) to objects in ``out_dir``, each
    with the flags of its kind (CASADI_FLAGS for CasADi's files, STRICT_FLAGS otherwise) and
    only the folder itself on the include path.  Returns file name -> object."""
    roles = generated_sources(folder, name)
    if sources is None:
        sources = roles["controller"] + roles["sim"]
    casadi = {p.name for p in roles["casadi"]}
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    objects = {}
    for src in sources:
        src = Path(src)
        flags = CASADI_FLAGS if src.name in casadi else STRICT_FLAGS
        obj = out_dir / f"{src.stem}{tag}.o"
        run([cc, *flags, opt, *extra, f"-I{folder}", "-c", src, "-o", obj])
        objects[src.name] = obj
    return objects


def defined_symbols(obj: Path, *, external_only: bool = True) -> list[tuple[str, str]]:
    """``(type, name)`` of the symbols an object defines (``nm --defined-only``)."""
    cmd = [find_tool("nm"), "--defined-only"] + (["-g"] if external_only else []) + [str(obj)]
    proc = subprocess.run(cmd, capture_output=True, text=True, check=True)
    out = []
    for line in proc.stdout.splitlines():
        parts = line.split()
        if len(parts) >= 3:
            out.append((parts[-2], parts[-1]))
    return out


_CACHE_DIR: Path | None = None


def tfcbf_cache_dir() -> Path:
    """One ``TFCBF_CACHE`` (delta estimates, harness builds) per test run, shared by the test
    files and the CLI subprocesses they start, removed at exit: the suite neither reads nor
    fills the user's ~/.cache/tfcbf_gen."""
    global _CACHE_DIR
    if _CACHE_DIR is None:
        import atexit
        import tempfile
        _CACHE_DIR = Path(tempfile.mkdtemp(prefix="tfcbf-test-cache-"))
        atexit.register(shutil.rmtree, _CACHE_DIR, True)
    return _CACHE_DIR


def tfcbf_env(**extra: str) -> dict[str, str]:
    """Environment for CLI subprocesses: the test cache, no TFCBF_DEBUG (tracebacks off)."""
    env = {k: v for k, v in os.environ.items() if k != "TFCBF_DEBUG"}
    env["TFCBF_CACHE"] = str(tfcbf_cache_dir())
    env.update(extra)
    return env


# Two single integrators and a custom model with drift, state-dependent input gain, a
# non-symmetric input box and per-input weights.  The horizon (8 s) exceeds the last
# deactivation (6 s), so every controller reaches its inactive state (status 1, H = inf).
_SMALL_TEAM_BODY = """\
[time]
horizon = 8.0
dt = 0.01
integrator = "rk4"

[defaults]
delta = 0.5
slack_weight = 100.0

[analysis]
delta_method = "fixed"
domain = { lower = [-4.0, -4.0], upper = [4.0, 4.0] }

[constants]
ga = [1.0, 0.5]
gb = [-1.0, 1.0]

[[agents]]
name = "a"
model = "single_integrator"
params = { dim = 2 }
x0 = [0.0, -1.0]
u_max = 3.0
task = "F[0,4](norm(a.p - ga) <= 0.5) & G[2,6](norm(a.p - b.p) <= 3)"

[[agents]]
name = "b"
model = "single_integrator"
params = { dim = 2 }
x0 = [1.0, 1.0]
task = "G[1,5](norm(b.p - gb) <= 1)"

[[agents]]
name = "c"
model = "custom"
states = ["px", "py"]
inputs = ["vx", "vy"]
outputs = { p = ["px", "py"] }
f = ["-0.1 * px", "0.05 * sin(py)"]
g = [["1", "0"], ["0", "2 + cos(px)"]]
x0 = [0.5, 0.5]
u_min = [-2.0, -1.0]
u_max = [1.0, 2.0]
input_weight = [1.0, 2.0]
task = "F[1,3](norm(c.p - a.p) <= 1.5)"
"""


def small_team_spec(name: str, description: str = "") -> str:
    """The TOML text of the small three-agent team the C tests share."""
    head = f'name = "{name}"\n' + (f'description = "{description}"\n' if description else "")
    return head + "\n" + _SMALL_TEAM_BODY


_ONE_AGENT_BODY = """
[time]
horizon = 2.0
dt = 0.1
[defaults]
delta = 0.1
[analysis]
delta_method = "fixed"
[[agents]]
name = "a"
model = "single_integrator"
params = { dim = 2 }
x0 = [0.0, 0.0]
u_max = 2.0
task = "F[0,1.5](norm(a.p - [1, 0]) <= 0.5)"
"""


def one_agent_spec(name: str) -> str:
    """A one-agent spec that builds and simulates in well under a second (fixed delta)."""
    return f'name = "{name}"\n' + _ONE_AGENT_BODY
