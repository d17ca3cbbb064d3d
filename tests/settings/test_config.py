"""`--config NAME|PATH`, the new settings of section 11, and `puma-contact settings`.

The command line runs for real in subprocesses; a recording is read back with
readback.read_recording.
"""

from __future__ import annotations

import subprocess
import tomllib

import pytest
from conftest import cli

from puma_contact.recording.readback import read_recording
from puma_contact.settings import SettingsError, resolve, resolve_sources


def one_error_line(proc: subprocess.CompletedProcess) -> str:
    lines = proc.stderr.strip().splitlines()
    assert proc.returncode == 2, (proc.returncode, proc.stdout, proc.stderr)
    assert len(lines) == 1, proc.stderr
    return lines[0]


def test_shipped_configs_by_name_with_or_without_toml():
    for name in ("paper_sim", "paper_sim.toml"):
        s = resolve(config=name)
        assert s["config"] == "paper_sim"
        assert (s["task"], s["hybrid"]) == ("paper_joint", "literal")
        assert s["wall"]["model"] == "spring" and s["wall"]["one_sided"] is False
        assert s["robot"] == {"motor_inertia": False, "joint_limits": False}
    assert resolve(config="table")["wall"]["side"] == "below"
    assert resolve()["config"] == ""


def test_config_stacks_after_scenario_and_preset_and_before_set(tmp_path):
    path = tmp_path / "mine.toml"
    path.write_text('preset = "contact"\ntau_d_amplitude = 3.0\nd_scale = 0.25\n[arhfpc]\nk0 = [7.0, 7.0, 7.0]\n')
    s, sources = resolve_sources(scenario=2, overrides={"d_scale": 0.5}, config=str(path))
    assert s["tau_d_amplitude"] == 3.0 and sources["tau_d_amplitude"] == "config"  # scenario 2 says 5
    assert s["arhfpc"]["k0"] == [7.0, 7.0, 7.0]  # the preset says 2
    assert s["arhfpc"]["kp0"] == 100.0 and sources["arhfpc.kp0"] == "preset"  # the config chose contact
    assert s["d_scale"] == 0.5 and sources["d_scale"] == "--set"
    assert s["config"] == str(path.resolve())


def test_a_run_with_a_config_of_ones_own_records_it(tmp_path):
    (tmp_path / "stiff.toml").write_text("[wall]\nk_e = 250.0\n")
    proc = cli(
        "run", "--config", "stiff.toml", "--controller", "pd", "--duration", "0.2", "--out", "x.mcap", cwd=tmp_path
    )
    assert proc.returncode == 0, proc.stderr
    stored = read_recording(tmp_path / "x.mcap").settings  # flat keys
    assert stored["wall.k_e"] == 250.0
    assert stored["config"] == str((tmp_path / "stiff.toml").resolve())


BAD_CONFIGS = {
    "unknown key": ("[wall]\nstiffness = 3.0\n", "wall.stiffness"),
    "bad choice": ('[wall]\nmodel = "rubber"\n', "wall.model"),
    "bad type": ('[robot]\nmotor_inertia = "yes"\n', "robot.motor_inertia"),
    "bad sign": ("d_scale = -1.0\n", "d_scale"),
    "names another config": ('config = "table"\n', "config"),
    "bad scenario": ("scenario = 7\n", "scenario"),
}


@pytest.mark.parametrize("text, key", BAD_CONFIGS.values(), ids=BAD_CONFIGS.keys())
def test_a_bad_config_is_one_settings_error_naming_file_and_key(tmp_path, text, key):
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(SettingsError) as info:
        resolve(config=str(path))
    message = str(info.value)
    assert str(path) in message and key in message and "\n" not in message, message


COMMANDS = {
    "run": ["run", "--out", "x.mcap"],
    "compare": ["compare", "--out", "grid"],
    "sweep": ["sweep", "--param", "d_scale", "--values", "0", "--out", "grid"],
    "smoke": ["smoke", "--out", "grid"],
    "info": ["info"],
    "feasibility": ["feasibility", "--out", "grid"],
    "settings": ["settings"],
}


@pytest.fixture(scope="module")
def bad_config_runs(tmp_path_factory):
    """Every command with an unknown key in a config, a bad value, and a missing file."""
    root = tmp_path_factory.mktemp("bad_config")
    (root / "unknown.toml").write_text("[wall]\nstiffness = 3.0\n")
    (root / "value.toml").write_text('[wall]\nside = "left"\n')
    jobs = {}
    for command, args in COMMANDS.items():
        for case in ("unknown.toml", "value.toml", "missing.toml"):
            folder = root / f"{command}_{case}"
            folder.mkdir()
            jobs[(command, case)] = (folder, [*args, "--config", str(root / case)])
    procs = {key: cli(*args, cwd=folder) for key, (folder, args) in jobs.items()}
    return root, jobs, procs


@pytest.mark.parametrize("command", COMMANDS)
def test_every_command_rejects_a_bad_config_with_one_line(bad_config_runs, command):
    root, jobs, procs = bad_config_runs
    for case, key in (("unknown.toml", "wall.stiffness"), ("value.toml", "wall.side"), ("missing.toml", "missing")):
        line = one_error_line(procs[(command, case)])
        assert str(root / case) in line and key in line, line
        assert procs[(command, case)].stdout == ""
        assert list(jobs[(command, case)][0].iterdir()) == []  # nothing written


@pytest.mark.parametrize(
    "setting, needle",
    [
        ("wall.model=rubber", "allowed values are plate, spring"),
        ("wall.side=left", "allowed values are above, below"),
        ("wall.one_sided=1", "expected a boolean"),
        ("robot.motor_inertia=no", "expected a boolean"),
        ("robot.joint_limits=0", "expected a boolean"),
    ],
)
def test_the_new_settings_are_validated(setting, needle):
    key, _, value = setting.partition("=")
    with pytest.raises(SettingsError, match=needle):
        resolve(overrides={key: tomllib.loads(f"v = {value}")["v"] if value[0].isdigit() else value})


def test_settings_command_prints_toml_with_sources(tmp_path):
    (tmp_path / "mine.toml").write_text("lambda_d = 15.0\n")
    args = ["--scenario", "2", "--config", "mine.toml", "--set", "d_scale=0.5", "--set", "preset=contact"]
    proc = cli("settings", *args, cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    comments, table = {}, ""
    for line in proc.stdout.splitlines():
        if line.startswith("["):
            table = line.strip("[]") + "."
        elif " = " in line and not line.startswith("#"):
            comments[table + line.split(" = ")[0]] = line.rsplit("# ", 1)[1]
    assert comments["tau_d_amplitude"] == "scenario"
    assert comments["lambda_d"] == "config"
    assert comments["d_scale"] == "--set"
    assert comments["arhfpc.kp0"] == "preset" and comments["force_pi.kp0"] == "default"
    assert comments["dt"] == "default" and comments["wall.side"] == "default"
    parsed = tomllib.loads(proc.stdout)
    want = resolve(scenario=2, overrides={"d_scale": 0.5, "preset": "contact"}, config=str(tmp_path / "mine.toml"))
    assert parsed == {k: v for k, v in want.items() if k != "config"}
    # Saved, the output runs again as a config and gives the same settings.
    (tmp_path / "dump.toml").write_text(proc.stdout)
    again = resolve(config=str(tmp_path / "dump.toml"))
    assert {k: v for k, v in again.items() if k != "config"} == parsed


def test_grid_cells_carry_the_config(tmp_path):
    from puma_contact.grid.compare import GridOptions, compare_cells
    from puma_contact.grid.smoke import smoke_cells

    cells = smoke_cells(0.1, tmp_path, "table") + compare_cells(
        ["pd"], [1, 2], {"config": "table"}, tmp_path, GridOptions(jobs=1)
    )
    for cell in cells:
        s = resolve(overrides=cell.overrides)
        assert (s["config"], s["wall"]["side"]) == ("table", "below"), cell.label
