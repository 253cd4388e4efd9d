"""One metrics stream: the SQLite table and the TensorBoard event files hold the same scalars."""

import math
import sqlite3
import struct

import pytest

from poem.store.metrics import MetricsLogger, TensorBoardSink
from poem.train.loop import Trainer

pytest.importorskip("tensorboardX")


def read_events(logdir):
    """(tag, step) → value of every scalar in the TFRecord event files under ``logdir``."""
    from tensorboardX.proto import event_pb2

    out = {}
    for path in sorted(logdir.glob("events.out.tfevents.*")):
        data = path.read_bytes()
        i = 0
        while i < len(data):
            (length,) = struct.unpack("<Q", data[i : i + 8])
            record = data[i + 12 : i + 12 + length]  # after the length's masked CRC
            i += 12 + length + 4  # and the record's
            event = event_pb2.Event.FromString(record)
            for v in event.summary.value:
                out[(v.tag, event.step)] = v.simple_value
    return out


def test_the_tensorboard_sink_writes_what_it_is_given(tmp_path):
    sink = TensorBoardSink(tmp_path / "tb")
    logger = MetricsLogger([sink])
    logger.write(10, {"a/x": 1.5, "a/nan": float("nan")}, 100.0)
    logger.write(20, {"a/x": -2.0}, 101.0)
    logger.close()
    logger.close()  # idempotent
    assert read_events(tmp_path / "tb") == {("a/x", 10): 1.5, ("a/x", 20): -2.0}
    with pytest.raises(RuntimeError, match="closed"):
        sink.write(30, {"a/x": 0.0}, 102.0)


@pytest.mark.slow
def test_a_run_logs_the_same_metrics_to_sqlite_and_tensorboard(tmp_path):
    from poem import experiment

    cfg = experiment.resolve("smoke", None, ["run.tensorboard=true", "league.total_frames=3000"])
    Trainer.create(cfg, tmp_path / "run", quiet=True).run()
    con = sqlite3.connect(tmp_path / "run" / "league.sqlite")
    table = {(n, f): v for n, f, v in con.execute("select name, total_frames, value from metrics")}
    con.close()
    events = read_events(tmp_path / "run" / "tensorboard")
    finite = {k: v for k, v in table.items() if v is not None and math.isfinite(v)}
    assert len(finite) > 20 and any(k[0].startswith("learner/") for k in finite)
    assert set(events) == set(finite)
    for k, v in finite.items():
        assert events[k] == pytest.approx(v, rel=1e-6, abs=1e-6)
