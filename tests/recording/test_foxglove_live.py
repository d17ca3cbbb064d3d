"""Issue 14: `run --foxglove-serve PORT`, joined by a real WebSocket client speaking the Foxglove
WebSocket protocol: it receives messages of every topic of the MCAP file, with the same schemas."""

from __future__ import annotations

import asyncio
import base64
import json
import socket
import struct
import subprocess
import sys
import time

import pytest
import websockets
from google.protobuf import descriptor_pb2, descriptor_pool, message_factory

from puma_contact.recording.readback import read_recording


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


async def _listen(url: str, seconds: float) -> tuple[dict, dict]:
    """Subscribe to every advertised channel; collect (log time, payload) per topic until the
    server closes or `seconds` pass."""
    deadline = time.monotonic() + 30
    while True:  # the server starts with the run: retry until it accepts
        try:
            ws = await websockets.connect(
                url, subprotocols=["foxglove.sdk.v1", "foxglove.websocket.v1"], max_size=None, open_timeout=3
            )
            break
        except OSError:
            if time.monotonic() > deadline:
                raise
            await asyncio.sleep(0.05)
    channels: dict[int, dict] = {}
    by_sub: dict[int, str] = {}
    got: dict[str, list] = {}
    end = time.monotonic() + seconds
    async with ws:
        try:
            while time.monotonic() < end:
                frame = await asyncio.wait_for(ws.recv(), timeout=max(end - time.monotonic(), 0.01))
                if isinstance(frame, str):
                    msg = json.loads(frame)
                    if msg.get("op") == "advertise":
                        new = [c for c in msg["channels"] if c["id"] not in channels]
                        for c in new:
                            channels[c["id"]] = c
                            by_sub[c["id"]] = c["topic"]
                        await ws.send(
                            json.dumps(
                                {
                                    "op": "subscribe",
                                    "subscriptions": [{"id": c["id"], "channelId": c["id"]} for c in new],
                                }
                            )
                        )
                elif frame[0] == 0x01:  # message data: opcode, subscription id, log time, payload
                    sub, stamp = struct.unpack_from("<IQ", frame, 1)
                    got.setdefault(by_sub[sub], []).append((stamp, bytes(frame[13:])))
        except (TimeoutError, websockets.ConnectionClosed):
            pass
    return {c["topic"]: c for c in channels.values()}, got


def _decoder(channel: dict):
    fds = descriptor_pb2.FileDescriptorSet.FromString(base64.b64decode(channel["schema"]))
    pool = descriptor_pool.DescriptorPool()
    for fd in fds.file:
        pool.Add(fd)
    return message_factory.GetMessageClass(pool.FindMessageTypeByName(channel["schemaName"]))


@pytest.fixture(scope="module")
def live(tmp_path_factory):
    folder = tmp_path_factory.mktemp("fox")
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
            "3",
            "--foxglove-serve",
            str(port),
            "--out",
            "f.mcap",
        ],
        cwd=folder,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    channels, got = asyncio.run(_listen(f"ws://127.0.0.1:{port}", seconds=60))
    out, err = proc.communicate(timeout=60)
    return proc.returncode, out, err, channels, got, folder / "f.mcap", port


def test_every_mcap_topic_is_served_with_its_schema(live):
    code, out, err, channels, got, path, port = live
    assert code == 0, err
    assert f"serving live to Foxglove at ws://127.0.0.1:{port}" in out
    rec = read_recording(path)
    from mcap.reader import make_reader

    with path.open("rb") as f:
        summary = make_reader(f).get_summary()
    mcap_topics = {c.topic: summary.schemas[c.schema_id] for c in summary.channels.values()}
    assert set(channels) == set(mcap_topics)
    for topic, schema in mcap_topics.items():
        assert channels[topic]["schemaName"] == schema.name
        assert (
            channels[topic]["encoding"]
            == summary.channels[next(i for i, c in summary.channels.items() if c.topic == topic)].message_encoding
        )
        if schema.encoding == "protobuf":
            assert base64.b64decode(channels[topic]["schema"]) == schema.data
    assert set(got) == set(mcap_topics), sorted(set(mcap_topics) - set(got))
    assert len(rec.rows) == 3000


def test_live_messages_equal_the_recorded_ones(live):
    _code, _out, _err, channels, got, path, _port = live
    rec = read_recording(path)
    for topic in ("/joint_states", "/force", "/controller/pd", "/tf"):
        recorded = dict(rec.messages[topic])
        assert len(got[topic]) > 100
        for stamp, payload in got[topic][:: max(1, len(got[topic]) // 50)]:
            assert recorded[stamp] == payload, topic
    status = json.loads(got["/run/status"][-1][1])
    assert status == rec.status
    scene = _decoder(channels["/scene"]).FromString(got["/scene"][-1][1])
    assert {e.id for e in scene.entities} >= {"plate"}
