"""A CLI run longer than metrics.transient: the printed force metrics are numbers, and every
printed metric is recomputed from the MCAP file with only `mcap` and numpy (the protobuf wire
format is decoded here by hand, the metric formulas are EXPERIMENT.md section 9's)."""

from __future__ import annotations

import re
import struct
import subprocess
import sys

import numpy as np
import pytest
from mcap.reader import make_reader

# Field numbers of the README's topics: t = 1, then the groups in order.
FIELDS = {
    "/joint_states": {2: "q", 3: "qd", 4: "tau_cmd", 5: "tau"},
    "/desired": {2: "q_d"},
    "/force": {2: "force", 4: "force_d"},
}


def _varint(buf: bytes, i: int) -> tuple[int, int]:
    shift = value = 0
    while True:
        b = buf[i]
        value |= (b & 0x7F) << shift
        i += 1
        if not b & 0x80:
            return value, i
        shift += 7


def decode(buf: bytes) -> dict[int, np.ndarray]:
    """A protobuf message of doubles (fixed64) and packed repeated doubles -> field number -> values."""
    out: dict[int, np.ndarray] = {}
    i = 0
    while i < len(buf):
        tag, i = _varint(buf, i)
        number, wire = tag >> 3, tag & 7
        if wire == 1:
            out[number] = np.array(struct.unpack_from("<d", buf, i))
            i += 8
        elif wire == 2:
            size, i = _varint(buf, i)
            out[number] = np.frombuffer(buf[i : i + size], "<f8")
            i += size
        else:
            raise ValueError(f"unexpected wire type {wire}")
    return out


def read_signals(path) -> dict[str, np.ndarray]:
    cols: dict[str, list] = {}
    with path.open("rb") as f:
        for _, channel, message in make_reader(f).iter_messages(topics=list(FIELDS)):
            fields = decode(message.data)
            if channel.topic == "/joint_states":
                cols.setdefault("t", []).append(fields.get(1, np.zeros(1))[0])
                cols.setdefault("stamp", []).append(message.log_time)  # the tick's time in whole ns
            for number, name in FIELDS[channel.topic].items():
                cols.setdefault(name, []).append(fields.get(number, np.zeros(1)))
    return {k: np.array(v).squeeze() for k, v in cols.items()}


# The force error is about -2.7 N at 2 s and -1.1 N at 2.5 s: with a 2.5 N band the run enters
# it near the end, for less than metrics.settle_hold = 1 s, so it is not settled.
BAND = 2.5


@pytest.fixture(scope="module")
def long_run(tmp_path_factory):
    path = tmp_path_factory.mktemp("long") / "pd.mcap"
    command = [
        "run",
        "--controller",
        "pd",
        "--duration",
        "2.5",
        "--set",
        "d_scale=0",
        "--set",
        f"metrics.settle_band={BAND}",
        "--out",
        str(path),
    ]
    proc = subprocess.run([sys.executable, "-m", "puma_contact", *command], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    return proc.stdout, read_signals(path)


def test_force_metrics_are_numbers_and_match_the_recording(long_run):
    out, s = long_run
    assert len(s["t"]) == 2500 and s["q"].shape == (2500, 3)
    err = s["force"] - s["force_d"]
    late = err[s["stamp"] >= 2_000_000_000]  # tick 2000's t field is 1.9999999999996 s, its stamp 2 s
    assert len(late) == 500
    rms, peak = np.sqrt(np.mean(late**2)), np.max(np.abs(late))
    line = next(x for x in out.splitlines() if x.startswith("force after 2 s"))
    assert "n/a" not in line
    assert f"RMS error {rms:.2f} N, max |error| {peak:.2f} N" in line
    assert "note:" not in out


def test_i_rse_joint_errors_and_torques_match_the_recording(long_run):
    out, s = long_run
    e = s["q"] - s["q_d"]
    err = s["force"] - s["force_d"]
    i_rse = np.mean(np.sqrt(np.sum(e**2, axis=1) + err**2))
    assert f"I_RSE (68): {i_rse:.3f}" in out
    assert "joint error RMS: " + " ".join(f"{x:.4f}" for x in np.sqrt(np.mean(e**2, axis=0))) + " rad" in out
    sat = np.mean(np.any(np.abs(s["tau_cmd"]) > [50.0, 50.0, 30.0], axis=1))
    peak = np.abs(s["tau_cmd"]).max(axis=0)
    assert f"saturation: {100 * sat:.1f} % of ticks; max |tau_cmd| " + " ".join(f"{x:.1f}" for x in peak) in out
    assert sat > 0 and peak[1] > 50  # commanded beyond the limit, so the saturation test means something
    np.testing.assert_array_equal(s["tau"], np.clip(s["tau_cmd"], [-50, -50, -30], [50, 50, 30]))


def test_settling_matches_the_definition(long_run):
    out, s = long_run
    inside = np.abs(s["force"] - s["force_d"]) <= BAND
    outside = np.flatnonzero(~inside)
    start = 0 if len(outside) == 0 else outside[-1] + 1
    held = (len(inside) - start) * 0.001
    assert 0 < held < 1.0  # in the band at the end, but not for settle_hold
    expected = f"settled to +-{BAND:g} N at {s['t'][start]:.2f} s" if held >= 1.0 else f"not settled to +-{BAND:g} N"
    assert re.search(r"(not settled|settled) to \+-[0-9.]+ N[^;\n]*", out).group(0).strip() == expected


def test_a_run_no_longer_than_the_transient_prints_a_note(tmp_path):
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "puma_contact",
            "run",
            "--controller",
            "pd",
            "--duration",
            "0.3",
            "--out",
            str(tmp_path / "short.mcap"),
        ],
        capture_output=True,
        text=True,
    )
    assert proc.returncode == 0, proc.stderr
    assert (
        "note: the force RMS and max need a run longer than metrics.transient = 2 s (this one is 0.3 s)" in proc.stdout
    )
