"""train.view.sources: LCM logs read and replayed into the view's handlers."""
import struct
import threading
from io import BytesIO

import pytest

from train.view import sources
from train.view.sources import log_events


def write_log(path, events):
    import lcm

    log = lcm.EventLog(str(path), "w", overwrite=True)
    for timestamp, channel, data in events:
        log.write_event(timestamp, channel, data)
    log.close()


def test_log_events_reads_lcm_logs_and_stops_at_a_truncated_event(tmp_path):
    events = [(1_000_000, "AERLOC_POSE", b"abc"), (2_000_000, "AERLOC_PARTICLES", bytes(range(200)))]
    write_log(tmp_path / "a.lcmlog", events)
    raw = (tmp_path / "a.lcmlog").read_bytes()
    assert list(log_events(BytesIO(raw))) == events
    assert list(log_events(BytesIO(raw[:-5]))) == events[:1]  # a logger still writing the second
    with pytest.raises(ValueError, match="not an LCM log"):
        list(log_events(BytesIO(b"\0" * 64)))
    with pytest.raises(ValueError, match="corrupt"):
        list(log_events(BytesIO(struct.pack(">IqqII", sources.LOG_SYNC, 0, 0, 1 << 20, 0))))


def test_replay_dispatches_every_event_and_reports_what_does_not_decode(tmp_path, capsys):
    write_log(tmp_path / "a.lcmlog", [(1, "A", b"1"), (2, "B", b"bad"), (3, "C", b"ignored"), (4, "A", b"2")])
    seen = []

    def broken(data):
        raise ValueError("truncated")

    with open(tmp_path / "a.lcmlog", "rb") as stream:
        sources.replay_log(stream, {"A": seen.append, "B": broken}, 0, threading.Event())
    assert seen == [b"1", b"2"]
    assert "skipped a message on B" in capsys.readouterr().err

