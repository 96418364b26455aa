"""Issue 24, items 2 and 6: what a trajectory CSV must be before it is judged, and what a
figure may cost.

Item 2 (silent wrong verdict): rows missing from the middle of a CSV, or a NaN in a state
column, were judged ("satisfied", "nan (violated)").  Every CSV is now checked by the reader
for finite values (``A.H`` may be ``inf``) and a uniform time grid, and a command that judges
against a spec checks that the grid's spacing is the spec's dt (docs/pipeline.md §5.1); the
robustness monitor refuses non-finite values it would evaluate.

Item 6 (resources): ``plot`` of a CSV with thousands of agents drew one 264-pixel panel per
agent (gigabytes of canvas).  The figures draw at most ``MAX_AGENTS_DRAWN`` agents and at
most ``MAX_POINTS_DRAWN`` points a line (README "Failure behaviour").
"""

from __future__ import annotations

import os
import subprocess
import sys

import matplotlib.image as mpimg
import numpy as np
import pytest

import cbuild
from tfcbf_gen.errors import SpecError
from tfcbf_gen.io import trajio
from tfcbf_gen.io.trajio import read_csv, write_csv
from tfcbf_gen.report import canvas, plots
from tfcbf_gen.report.robustness import robustness
from tfcbf_gen.spec.load import parse_spec

CLI = [sys.executable, "-m", "tfcbf_gen"]
SPEC = cbuild.one_agent_spec("csvgrid")  # horizon 2 s, dt 0.1 s, one planar agent "a"


def run(*args, cwd=None):
    return subprocess.run(CLI + [str(a) for a in args], capture_output=True, text=True,
                          cwd=cwd, env=cbuild.tfcbf_env(), timeout=600)


@pytest.fixture(scope="module")
def simulated(tmp_path_factory):
    """The spec and the trajectory `simulate` (Python) writes for it."""
    d = tmp_path_factory.mktemp("csvgrid")
    spec = d / "csvgrid.toml"
    spec.write_text(SPEC)
    csv = d / "py.csv"
    proc = run("simulate", spec, "-o", csv)
    assert proc.returncode == 0, proc.stderr
    return spec, csv


def edited(tmp_path, csv, name, edit):
    """A copy of ``csv`` whose lines (header included) ``edit`` changes."""
    lines = csv.read_text().splitlines()
    out = tmp_path / name
    out.write_text("\n".join(edit(lines)) + "\n")
    return out


def refused(proc, csv, line: int, *words):
    """exit 2, one located line `CSV: error: line N: ...`, no traceback."""
    assert proc.returncode == 2, (proc.returncode, proc.stdout, proc.stderr)
    assert proc.stderr.startswith(f"{csv}: error: line {line}: "), proc.stderr
    assert "Traceback" not in proc.stderr and proc.stdout == ""
    for w in words:
        assert w in proc.stderr, (w, proc.stderr)


def set_cell(lines, line: int, column: str, value: str):
    cols = lines[0].split(",")
    cells = lines[line - 1].split(",")
    cells[cols.index(column)] = value
    return lines[:line - 1] + [",".join(cells)] + lines[line:]


# ------------------------------------------------------------------------------ item 2


def test_item2_rows_missing_from_the_middle_are_refused_not_judged(simulated, tmp_path):
    spec, csv = simulated
    assert "satisfied" in run("robustness", spec, csv).stdout  # the full run is judged
    # samples 7, 8, 9 (lines 9..11) removed: t jumps from 0.6 to 1.0
    holes = edited(tmp_path, csv, "holes.csv", lambda ls: ls[:8] + ls[11:])
    refused(run("robustness", spec, holes), holes, 9, "off the uniform time grid",
            "3 samples missing before this line")
    refused(run("robustness", spec, holes, "--json"), holes, 9)
    refused(run("plot", holes, "-o", tmp_path / "figs"), holes, 9)  # no spec: still refused
    refused(run("plot", holes, "--spec", spec, "-o", tmp_path / "figs"), holes, 9)
    assert not (tmp_path / "figs").exists()


def test_item2_nan_in_a_state_column_is_refused_not_judged(simulated, tmp_path):
    spec, csv = simulated
    bad = edited(tmp_path, csv, "nan.csv", lambda ls: set_cell(ls, 7, "a.x0", "nan"))
    refused(run("robustness", spec, bad), bad, 7, "a.x0 = nan", "must be finite")
    refused(run("plot", bad, "-o", tmp_path / "figs"), bad, 7, "a.x0 = nan")
    inf = edited(tmp_path, csv, "inf.csv", lambda ls: set_cell(ls, 12, "a.x1", "-inf"))
    refused(run("robustness", spec, inf), inf, 12, "a.x1 = -inf")


def test_item2_a_grid_of_another_dt_is_refused_by_commands_that_use_the_spec(simulated,
                                                                             tmp_path):
    """Every other row kept: a uniform grid, but of 0.2 s, not the spec's 0.1 s."""
    spec, csv = simulated
    halved = edited(tmp_path, csv, "every2.csv", lambda ls: ls[:1] + ls[1::2])
    refused(run("robustness", spec, halved), halved, 3, "0.2 s apart", "spec's dt is 0.1 s")
    refused(run("plot", halved, "--spec", spec, "-o", tmp_path / "f"), halved, 3, "0.2 s")
    assert run("plot", halved, "-o", tmp_path / "f").returncode == 0  # no spec: a valid grid


def test_item2_the_writers_of_the_tool_read_back(simulated, tmp_path):
    """simulate (repr) and the C harness (%.17g) write t_i = i * dt rounded once; both read
    back under the spec's dt, and an inf barrier (no term active) is accepted."""
    spec, csv = simulated
    c = tmp_path / "c.csv"
    proc = run("simulate", spec, "--backend", "c", "-o", c)
    assert proc.returncode == 0, proc.stderr
    for path in (csv, c):
        table = read_csv(path, dt=0.1)
        assert np.array_equal(table.column("t"), np.arange(21) * 0.1)
        proc = run("robustness", spec, path)
        assert proc.returncode == 0 and "satisfied" in proc.stdout, proc.stderr
    late = edited(tmp_path, csv, "inf_h.csv", lambda ls: set_cell(ls, 20, "a.H", "inf"))
    assert run("robustness", spec, late).returncode == 0
    neg = edited(tmp_path, csv, "neg_h.csv", lambda ls: set_cell(ls, 20, "a.H", "-inf"))
    refused(run("robustness", spec, neg), neg, 20, "a.H = -inf")


@pytest.mark.parametrize("dt", [0.1, 0.01, 0.005, 0.003, 1 / 3, 0.7, 2.5e-4, 1.0])
def test_item2_times_i_dt_rounded_in_double_and_float32_are_on_the_grid(dt):
    n = 200_001
    t = np.arange(n) * dt  # what simulate and the C harness (double) write
    assert not trajio.off_grid(t, t[0], t[1] - t[0]).any()
    assert trajio.same_period(t[1] - t[0], dt)
    t32 = (np.arange(n, dtype=np.float32) * np.float32(dt)).astype(float)  # a float32 build
    assert not trajio.off_grid(t32, t32[0], t32[1] - t32[0]).any()
    assert trajio.same_period(t32[1] - t32[0], dt)
    cut = t[123:]  # a run that starts late is a grid too
    assert not trajio.off_grid(cut, cut[0], cut[1] - cut[0]).any()
    assert not trajio.same_period(2 * dt, dt) and not trajio.same_period(dt * (1 + 1e-5), dt)


def test_item2_one_missing_row_is_found_anywhere_in_a_long_run():
    """A relative tolerance alone would accept one missing period after 1e6 samples: it is
    capped at a quarter period."""
    dt, n = 0.001, 2_000_001
    t = np.arange(n) * dt
    for k in (2, 1_000, 1_999_999):
        holes = np.delete(t, k)
        off = trajio.off_grid(holes, holes[0], holes[1] - holes[0])
        assert off.any() and int(np.argmax(off)) == k, k


def test_item2_reader_locates_the_first_bad_line_counting_blank_lines(tmp_path):
    head = "t,a.x0,a.x1,a.u0,a.u1,a.H,a.eps\n"
    row = "{t!r},0.5,1,0,0,{h},0\n"
    good = [row.format(t=i * 0.1, h="inf" if i > 3 else "-1") for i in range(6)]
    p = tmp_path / "ok.csv"
    p.write_text(head + "".join(good))
    assert read_csv(p, dt=0.1).data.shape == (6, 7)
    p.write_text(head + "\n" + "".join(good[:3]) + "\n" + "".join(good[4:]))
    with pytest.raises(SpecError, match=r"line 7: .*1 sample missing") as info:
        read_csv(p)
    assert info.value.filename == str(p)
    for value, what in (("nan", "a.x0 = nan"), ("inf", "a.x0 = inf")):
        p.write_text(head + "".join(good[:2]) + good[2].replace("0.5", value) + "".join(good[3:]))
        with pytest.raises(SpecError, match=f"line 4: {what}"):
            read_csv(p)
    p.write_text(head + "nan,0,0,0,0,0,0\n")
    with pytest.raises(SpecError, match="line 2: t = nan"):
        read_csv(p)
    # the first problem wins, also when a later line has another one
    p.write_text(head + "".join(good[:2]) + good[2].replace("0.5", "nan") + "1,2\n")
    with pytest.raises(SpecError, match="line 4: a.x0 = nan"):
        read_csv(p)
    # across blocks: a hole after the first block of rows
    rows = [f"{i * 0.5!r},0\n" for i in range(trajio._CHUNK + 50) if i != trajio._CHUNK + 7]
    p.write_text("t,v\n" + "".join(rows))
    with pytest.raises(SpecError, match=f"line {trajio._CHUNK + 9}: .*1 sample missing"):
        read_csv(p)


def test_item2_monitor_refuses_non_finite_states_of_in_memory_data():
    from test_robustness import as_table, line, make_spec, make_trajectory
    spec = make_spec({"a": "G[0,2](a.p[0] <= 3)"})
    t = np.arange(11.0)
    x = line(t)
    x[4, 1] = np.nan
    for data in (make_trajectory(spec, t, {"a": x}), as_table(make_trajectory(spec, t,
                                                                             {"a": x}))):
        with pytest.raises(SpecError, match=r"sample 4 \(t = 4\).*a\.x1 = nan"):
            robustness(spec, data)


# ------------------------------------------------------------------------------ item 6


def wide_csv(path, agents: int, rows: int) -> None:
    cols = ["t"] + [f"a{k}.{c}" for k in range(agents) for c in
                    ("x0", "x1", "u0", "u1", "H", "eps")]
    rng = np.random.default_rng(0)
    write_csv(path, cols, np.column_stack([np.arange(rows) * 0.1,
                                           rng.normal(size=(rows, len(cols) - 1))]))


def test_item6_plot_draws_at_most_the_agent_limit_and_says_so(tmp_path):
    drawn, agents = 16, 40  # the limit README "Failure behaviour" documents
    csv = tmp_path / "wide.csv"
    wide_csv(csv, agents, 12)
    proc = subprocess.Popen(CLI + ["plot", str(csv), "-o", str(tmp_path / "figs")],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env=cbuild.tfcbf_env())
    err = proc.stderr.read()  # a few lines; then the exit and the child's peak RSS
    _, status, usage = os.wait4(proc.pid, 0)
    proc.returncode = os.waitstatus_to_exitcode(status)
    proc.stdout.close()
    proc.stderr.close()
    assert proc.returncode == 0, err
    height = mpimg.imread(tmp_path / "figs" / "barriers.png").shape[0]
    assert height <= (0.6 + 2.2 * drawn) * canvas.DPI + 1  # was one 264-pixel panel an agent
    assert f"warning: the first {drawn} of {agents} agents are drawn" in err
    assert usage.ru_maxrss < 600_000, f"peak RSS {usage.ru_maxrss / 1024:.0f} MiB"
    assert canvas.MAX_AGENTS_DRAWN == drawn


def test_item6_lines_are_thinned_keeping_spikes_and_gaps():
    n = 1_000_003
    v = np.sin(np.arange(n) * 1e-4)
    v[777_777] = 50.0  # a one-sample spike
    v[400_000:400_010] = np.nan  # a gap
    keep = canvas.drawn_samples(v)
    assert len(keep) <= canvas.MAX_POINTS_DRAWN
    assert {0, n - 1, 777_777} <= set(keep.tolist()) and np.isnan(v[keep]).any()
    assert np.all(np.diff(keep) > 0)
    two = canvas.drawn_samples(v, -v)  # both series of a pair
    assert len(two) <= canvas.MAX_POINTS_DRAWN
    assert canvas.drawn_samples(v[:canvas.MAX_POINTS_DRAWN]) == slice(None)


def test_item6_paths_are_thinned_to_a_fraction_of_a_pixel():
    """A path is not a function of time: it keeps the samples where it enters another cell
    of a fine grid, then at most MAX_PATH_POINTS of them."""
    n = 2_000_001
    a = np.arange(n) * 1e-3  # 318 turns of the unit circle
    x, y = np.cos(a), np.sin(a)
    keep = canvas.drawn_path(x, y)
    assert len(keep) <= canvas.MAX_PATH_POINTS and keep[0] == 0 and keep[-1] == n - 1
    r = np.hypot(x[keep], y[keep])
    mid = np.hypot((x[keep][1:] + x[keep][:-1]) / 2, (y[keep][1:] + y[keep][:-1]) / 2)
    assert np.allclose(r, 1.0) and mid.min() > 0.999  # chords stay on the circle
    still = np.zeros(n)  # a robot that stays put: two points
    assert len(canvas.drawn_path(still, still)) <= 2
    assert canvas.drawn_path(x[:1000], y[:1000]) == slice(None)


def test_item6_figures_draw_long_runs_with_bounded_points(tmp_path):
    spec = parse_spec(SPEC)
    n = 60_001
    t = np.arange(n) * 1e-3
    table = trajio.Table(("t", "a.x0", "a.x1", "a.u0", "a.u1", "a.H", "a.eps"),
                         np.column_stack([t, np.cos(t), np.sin(t), -np.sin(t), np.cos(t),
                                          0.1 * t, np.exp(-t)]), "long.csv")
    _, series = plots._read(table, spec)
    for fig, limit in ((plots._barriers(t, series, {}, {}, {}), canvas.MAX_POINTS_DRAWN),
                       (plots._inputs(t, series), canvas.MAX_POINTS_DRAWN),
                       (plots._slack(t, series), canvas.MAX_POINTS_DRAWN),
                       (plots.paths_figure(t, series, 1.0), canvas.MAX_PATH_POINTS)):
        lines = [ln for ax in fig.axes for ln in ax.get_lines()]
        assert lines and max(len(ln.get_xdata()) for ln in lines) <= limit
    assert len(plots.plot_all(table, spec, out_dir=tmp_path)) == 4
