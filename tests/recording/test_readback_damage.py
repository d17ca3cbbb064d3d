"""Readback tells damage from a cut: a finished recording's chunk that does not decompress is
damage, whatever byte was hit; only where its recorder said a write failed may a chunk be cut."""

from __future__ import annotations

from mcap_files import chunk_data_span

from puma_contact.recording.readback import RecordingError, read_recording


def test_every_flipped_bit_in_a_finished_recording_is_damage(short_recording, tmp_path):
    """Before, a flip that left the chunk undecompressable read as a file cut there (no status,
    'recovered ... from a truncated recording', exit 0): 31 of these 117 flips."""
    data = short_recording.read_bytes()
    start, size = chunk_data_span(data)
    damaged, missed = tmp_path / "damaged.mcap", []
    for k in range(0, size, 7):
        flipped = bytearray(data)
        flipped[start + k] ^= 0x10
        damaged.write_bytes(bytes(flipped))
        try:
            read_recording(damaged)
        except RecordingError as exc:
            assert "damaged" in str(exc)
        else:
            missed.append(k)
    assert missed == [], f"{len(missed)} of {len(range(0, size, 7))} flips read as no damage"


def test_a_recording_cut_short_still_reads_up_to_the_cut(short_recording, tmp_path):
    data = short_recording.read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: len(data) - 100])  # the summary and footer gone: a killed run
    rec = read_recording(cut)
    assert rec.status is not None and len(rec.rows) == 300  # the last chunk (the status) is whole
