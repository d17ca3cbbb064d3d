"""Issue 14, the researcher's experience, through the real CLI: a verdict and provenance in the
summary, grid exit codes, viewer failures reported up front, CLI polish."""

from __future__ import annotations

import re
import signal
import socket
import subprocess
import sys
import time

import pytest
from conftest import cli

from puma_contact import __version__


def no_display(monkeypatch: pytest.MonkeyPatch) -> None:
    """No display for this test's in-process commands (read when a viewer would be opened)."""
    for name in ("DISPLAY", "WAYLAND_DISPLAY"):
        monkeypatch.delenv(name, raising=False)


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


# ------------------------------------------------------------------ 1, 5: verdict and provenance


@pytest.fixture(scope="module")
def default_run(tmp_path_factory):
    folder = tmp_path_factory.mktemp("default")
    return cli("run", "--duration", "1.5", "--out", "d.mcap", cwd=folder)


def test_default_run_verdict_names_the_saturated_joint_and_feasibility(default_run):
    out = default_run.stdout
    assert default_run.returncode == 0, default_run.stderr
    verdict = [line for line in out.splitlines() if line.startswith("verdict: ")]
    assert len(verdict) == 1, out
    # Joint 3 is the joint saturated most often (100 % of the ticks when rounded).
    assert re.match(
        r"verdict: joint 3 was saturated on 100 % of the ticks \(commanded up to \d+ N m against its "
        r"30 N m limit\)",
        verdict[0],
    ), verdict[0]
    assert "`puma-contact feasibility`" in verdict[0]
    assert "also: contact was lost for 0.5 s" in out
    assert "also: the disturbance observer is off by" in out
    assert (
        "puma-contact run --scenario 1 --controller arhfpc --set duration=1.5 --set d_scale=0 --set preset=contact"
        in out
    )
    # The verdict ends the summary, before the recording line.
    assert out.index("verdict: ") > out.index("observer RMS")


def test_working_run_verdict_says_contact_held(tmp_path):
    proc = cli(
        "run", "--duration", "3", "--set", "d_scale=0", "--set", "preset=contact", "--out", "w.mcap", cwd=tmp_path
    )
    assert proc.returncode == 0, proc.stderr
    assert re.search(r"^verdict: contact held; force RMS error \d\.\d\d N after the transient$", proc.stdout, re.M)
    assert "feasibility" not in proc.stdout


def test_summary_header_and_start_line_carry_the_provenance(tmp_path):
    proc = cli(
        "run", "--controller", "pd", "--duration", "0.2", "--set", "wall.k_e=300", "--out", "p.mcap", cwd=tmp_path
    )
    lines = proc.stdout.splitlines()
    assert lines[0].startswith("starting: scenario 1, controller pd, preset paper, ")
    assert lines[0].endswith("overrides wall.k_e=300 duration=0.2; 0.2 s simulated -> p.mcap")
    header = next(line for line in lines if line.startswith("run: "))
    assert header == (
        "run: scenario 1, controller pd, preset paper, task plate_sweep (projected), d_scale 1, "
        "tau_d_scale 1, overrides wall.k_e=300 duration=0.2"
    )


# ------------------------------------------------------------------ 3: grid exit codes


@pytest.fixture(scope="module")
def faulting_sweep(tmp_path_factory):
    # At d_scale 3 smc loses contact for 0.4 s from the end of the grace time on: with
    # max_contact_loss = 0.05 that is a fault, with 0 (off) the run completes.
    folder = tmp_path_factory.mktemp("sweep")
    args = (
        "sweep",
        "--param",
        "faults.max_contact_loss",
        "--values",
        "0,0.05",
        "--controllers",
        "smc",
        "--set",
        "d_scale=3",
        "--duration",
        "1.5",
        "--jobs",
        "2",
        "--figure-format",
        "svg",
        "--out",
        "g",
    )
    first = cli(*args, cwd=folder)
    strict = cli(*args, "--resume", "--strict", cwd=folder)
    return first, strict, folder / "g"


def test_a_fault_is_a_result_exit_0_and_counted_on_stderr(faulting_sweep):
    first, _, _ = faulting_sweep
    assert first.returncode == 0, first.stderr
    assert "1 of 2 runs ended in a fault" in first.stderr
    assert "| smc | 0.05 |" in first.stdout and "fault (contact lost" in first.stdout


def test_strict_exits_3_on_a_fault_and_resume_says_what_it_skips(faulting_sweep):
    _, strict, _ = faulting_sweep
    assert strict.returncode == 3, strict.stderr
    assert "1 of 2 runs ended in a fault" in strict.stderr
    # The faulted run is a result too: resume keeps it (issue 26).
    assert re.search(r"^resume: 2 of 2 runs already done in g, skipping them$", strict.stdout, re.M), strict.stdout


# ------------------------------------------------------------------ 2: viewer failures


def test_spawn_without_a_display_fails_at_once_and_writes_nothing(tmp_path, monkeypatch):
    no_display(monkeypatch)
    proc = cli("run", "--duration", "0.2", "--rerun-spawn", "--out", "s.mcap", cwd=tmp_path)
    assert proc.returncode == 2 and "starting:" not in proc.stdout  # refused before the run
    assert proc.stderr.splitlines() == [
        "puma-contact: error: --rerun-spawn: no display to open a viewer on ($DISPLAY and $WAYLAND_DISPLAY are "
        "unset); save an .rrd instead, or serve the stream and join from a machine with a display"
    ]
    assert not (tmp_path / "s.mcap").exists()


def test_connect_to_a_dead_address_fails_before_the_run(tmp_path):
    url = f"rerun+http://127.0.0.1:{free_port()}/proxy"
    proc = cli("run", "--duration", "0.2", "--rerun-connect", url, "--out", "c.mcap", cwd=tmp_path)
    assert proc.returncode == 2 and "starting:" not in proc.stdout  # refused before the run
    assert len(proc.stderr.splitlines()) == 1 and f"--rerun-connect {url}: no viewer at 127.0.0.1:" in proc.stderr
    assert not (tmp_path / "c.mcap").exists()


@pytest.fixture(scope="module")
def small_recording(tmp_path_factory):
    folder = tmp_path_factory.mktemp("replay")
    proc = cli("run", "--controller", "pd", "--duration", "0.3", "--out", "r.mcap", cwd=folder)
    assert proc.returncode == 0, proc.stderr
    return folder


def test_replay_without_a_display_and_to_a_dead_viewer_fail_at_once(small_recording, monkeypatch):
    folder = small_recording
    no_display(monkeypatch)
    spawn = cli("replay", "r.mcap", "--spawn", cwd=folder)
    assert spawn.returncode == 2 and spawn.stderr.startswith("puma-contact: error: replay --spawn: no display")
    saved = cli("replay", "r.mcap", "--save", "r.rrd", cwd=folder)
    assert saved.returncode == 0 and saved.stdout.splitlines()[-1] == "wrote r.rrd"
    opened = cli("replay", "r.rrd", cwd=folder)
    assert opened.returncode == 2 and "opened in a viewer" not in opened.stdout
    assert opened.stderr.startswith("puma-contact: error: replay r.rrd: no display")
    url = f"rerun+http://127.0.0.1:{free_port()}/proxy"
    dead = cli("replay", "r.rrd", "--connect", url, cwd=folder)
    assert dead.returncode == 2 and f"--connect {url}: no viewer at" in dead.stderr


def test_replay_save_needs_rrd_and_a_mcap_input(small_recording):
    folder = small_recording
    wrong = cli("replay", "r.mcap", "--save", "r.txt", cwd=folder)
    assert wrong.returncode == 2 and "--save r.txt: the file must end in .rrd" in wrong.stderr
    assert not (folder / "r.txt").exists()
    cli("replay", "r.mcap", "--save", "s.rrd", cwd=folder)
    ignored = cli("replay", "s.rrd", "--save", "t.rrd", cwd=folder)
    assert ignored.returncode == 2 and "goes with a .mcap input" in ignored.stderr


def test_serve_prints_the_url_and_serve_wait_keeps_serving_until_ctrl_c(tmp_path):
    port = free_port()
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "puma_contact",
            "run",
            "--controller",
            "pd",
            "--duration",
            "0.3",
            "--rerun-serve",
            str(port),
            "--rerun-serve-wait",
            "--out",
            "v.mcap",
        ],
        cwd=tmp_path,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        lines = []
        while not lines or not lines[-1].startswith("still serving"):
            line = proc.stdout.readline()
            assert line, proc.stderr.read()
            lines.append(line.strip())
        assert f"serving the Rerun stream; join with: rerun rerun+http://127.0.0.1:{port}/proxy" in lines
        time.sleep(1.0)
        assert proc.poll() is None  # the run is over, the server stays
        with socket.create_connection(("127.0.0.1", port), timeout=3):
            pass
        proc.send_signal(signal.SIGINT)
        assert proc.wait(timeout=15) == 0
    finally:
        if proc.poll() is None:
            proc.kill()


# ------------------------------------------------------------------ 9: CLI polish


def test_version_and_defaults_in_help(tmp_path):
    version = cli("--version", cwd=tmp_path)
    assert version.stdout.strip() == f"puma-contact {__version__}"
    text = " ".join(cli("run", "--help", cwd=tmp_path).stdout.split())
    assert "--duration SECONDS simulated time (default: 30)" in text
    assert "(default: arhfpc)" in text
    grid = " ".join(cli("compare", "--help", cwd=tmp_path).stdout.split())
    assert "(default: arhfpc,pd,smc,backstepping)" in grid and "(default: 1,2,3)" in grid


def test_progress_lines_off_a_tty(tmp_path):
    # Progress is reported per recorded block: ten blocks of 0.1 s.
    proc = cli(
        "run",
        "--controller",
        "pd",
        "--duration",
        "1",
        "--set",
        "recording.block_ticks=100",
        "--out",
        "t.mcap",
        cwd=tmp_path,
    )
    lines = [line for line in proc.stderr.splitlines() if line.startswith("progress: ")]
    assert lines == [f"progress: {10 * k} % ({k / 10:g} of 1 s simulated)" for k in range(1, 11)]


# ------------------------------------------------------------------ 5, 6: figures


@pytest.fixture(scope="module")
def svg_compare(tmp_path_factory):
    # backstepping drives the plate into its upper stop at t = 1.89 s: a fault inside the run.
    folder = tmp_path_factory.mktemp("figs")
    proc = cli(
        "compare",
        "--controllers",
        "pd,backstepping",
        "--scenarios",
        "1",
        "--duration",
        "2.2",
        "--set",
        "preset=contact",
        "--figure-format",
        "svg",
        "--jobs",
        "2",
        "--out",
        "c",
        cwd=folder,
    )
    assert proc.returncode == 0, proc.stderr
    return folder / "c"


def test_compare_figures_in_svg_carry_provenance_and_paper_numbers(svg_compare):
    force = (svg_compare / "force_s1.svg").read_text()
    assert not list(svg_compare.glob("*.png"))
    assert "scenario 1, preset contact, d_scale 1, tau_d_scale 1, task plate_sweep, 2.2 s" in force
    assert "puma-contact compare --controllers pd,backstepping" in force
    assert "the paper&#39;s Fig. 6" in force or "the paper's Fig. 6" in force
    assert "λ" in force and "time [s]" in force  # the label $\lambda$ [N], glyph by glyph


def test_one_colour_per_controller_in_compare_and_sweep(svg_compare, faulting_sweep):
    from puma_contact.grid.figures import COLORS

    force = (svg_compare / "force_s1.svg").read_text()
    assert f"stroke: {COLORS['pd']}" in force and f"stroke: {COLORS['backstepping']}" in force
    sweep = (faulting_sweep[2] / "i_rse_vs_faults_max_contact_loss.svg").read_text()
    assert f"stroke: {COLORS['smc']}" in sweep
    # Only smc ran: no line in another controller's (or matplotlib's default first) colour.
    assert COLORS["arhfpc"] not in sweep and COLORS["pd"] not in sweep
    assert COLORS["smc"] not in force


def test_faulted_runs_are_marked_on_sweep_figures(faulting_sweep):
    sweep = (faulting_sweep[2] / "i_rse_vs_faults_max_contact_loss.svg").read_text()
    assert "ended in a fault (metrics of the part run)" in sweep
    assert "I_RSE (68)" in sweep and "swept: faults.max_contact_loss" in sweep


def test_torque_panels_draw_the_limits_and_force_panels_the_fault(svg_compare):
    from puma_contact.grid import figures

    runs = {c: figures._load(svg_compare / f"s1_{c}.mcap") for c in ("pd", "backstepping")}
    limits = [50.0, 50.0, 30.0]
    fig = figures._joint_grid(runs, "control_effort", 1, "torque", "torque [N m]", lambda a: a["tau"], limits=limits)
    for j, row in enumerate(fig.axes[i * 2 : (i + 1) * 2] for i in range(3)):
        for ax in row:
            levels = {line.get_ydata()[0] for line in ax.lines if len(set(line.get_ydata())) == 1}
            assert {limits[j], -limits[j]} <= levels
    fault = runs["backstepping"]["fault"]
    assert fault is not None and 1.0 < fault < 2.1 and runs["pd"]["fault"] is None
    fig = figures._panels(runs, "force", 1, "force", "force [N]", lambda a: a["force"])
    pd_ax, bs_ax = fig.axes
    vertical = [line.get_xdata()[0] for line in bs_ax.lines if len(set(line.get_xdata())) == 1]
    assert vertical == [fault]
    assert not [line for line in pd_ax.lines if len(set(line.get_xdata())) == 1]


def test_bad_figure_format_exits_2(tmp_path):
    proc = cli("compare", "--figure-format", "jpg", "--out", "x", cwd=tmp_path)
    assert proc.returncode == 2 and "--figure-format jpg: allowed values are png, svg, pdf" in proc.stderr


# ------------------------------------------------------------------ 10: size


def test_mcap_chunks_are_lz4_and_the_rrd_has_few_large_chunks(tmp_path):
    import warnings

    from mcap.reader import make_reader
    from rerun.chunk import RrdReader

    proc = cli("run", "--controller", "pd", "--duration", "3", "--out", "z.mcap", "--rerun-save", "z.rrd", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    with (tmp_path / "z.mcap").open("rb") as f:
        summary = make_reader(f).get_summary()
    assert summary.chunk_indexes and {c.compression for c in summary.chunk_indexes} == {"lz4"}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        chunks = RrdReader(str(tmp_path / "z.rrd")).stream().to_chunks()
    series = [c for c in chunks if c.entity_path == "/signals/joint1/error" and not c.is_static]
    # Three blocks of 1000 ticks, saved in one batch: one chunk, all 3000 rows.
    assert [c.num_rows for c in series] == [3000]


def test_the_config_file_is_named_in_the_header_and_not_as_an_override(tmp_path):
    proc = cli("run", "--config", "paper_sim", "--duration", "0.2", "--out", "c.mcap", cwd=tmp_path)
    header = next(line for line in proc.stdout.splitlines() if line.startswith("run: "))
    assert header.endswith(", config paper_sim, overrides duration=0.2"), header
