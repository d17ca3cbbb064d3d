"""Issue 26: `run --realtime FACTOR` paces the loop to wall time; without it a run is as fast
as it goes. Only lower bounds on wall time: a loaded machine makes any run slower."""

from __future__ import annotations

import pytest

from puma_contact.cli import build_parser, main
from puma_contact.experiment.loop import CHUNK_TICKS, Experiment, Pacer
from puma_contact.settings import resolve


def test_a_paced_run_takes_at_least_its_simulated_time_over_the_factor():
    factor, duration = 2.0, 1.0
    result = Experiment(resolve(overrides={"controller": "pd", "duration": duration})).simulate(
        keep_rows=False, realtime=factor
    )
    assert result.status == "completed" and result.ticks == 1000
    assert result.wall_time >= duration / factor


def test_the_paced_chunks_are_short_and_the_default_is_unchanged():
    assert Pacer(1.0, 0.001).chunk_ticks() == 20  # 20 ms of wall time at real time
    assert Pacer(0.001, 0.001).chunk_ticks() == 1
    assert Pacer(1000.0, 0.001).chunk_ticks() == CHUNK_TICKS


def test_bare_realtime_means_real_time():
    assert build_parser().parse_args(["run", "--realtime"]).realtime == "1"
    assert build_parser().parse_args(["run"]).realtime is None


@pytest.mark.parametrize("value", ["0", "-1", "abc", "nan", "inf"])
def test_bad_factors_are_one_line_and_exit_2(value, capsys, tmp_path):
    assert main(["run", "--duration", "0.1", "--out", str(tmp_path / "r.mcap"), "--realtime", value]) == 2
    err = capsys.readouterr().err
    assert err == f"puma-contact: error: --realtime {value}: allowed a number > 0 (1 = real time, 0.5 = half speed)\n"
    assert not (tmp_path / "r.mcap").exists()
