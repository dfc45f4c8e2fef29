"""Logging beside metrics.csv: the end-of-run summary and optional TensorBoard scalars."""

from __future__ import annotations

import csv
import struct

import pytest

from hyper_trainers.cli import main

ARGS = ["--env", "CartPole-v1", "--algo", "cmaes", "--pop-size", "4", "--generations", "2"]


def test_end_of_run_summary(tmp_path, capsys):
    out = tmp_path / "run"
    assert main([*ARGS, "--out", str(out)]) == 0
    printed = capsys.readouterr()
    assert "best fitness" in printed.out and "stopped by generations" in printed.out
    assert "2 generations, 8 evaluations" in printed.err and "s wall time" in printed.err
    assert str(out / "metrics.csv") in printed.err and f"hyper-train replay {out}" in printed.err


def test_tensorboard_scalars(tmp_path):
    pytest.importorskip("tensorboard")
    out = tmp_path / "run"
    assert main([*ARGS, "--tensorboard", "--out", str(out)]) == 0
    events = list((out / "tensorboard").glob("events.out.tfevents.*"))
    assert events and events[0].stat().st_size > 100
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    accumulator = EventAccumulator(str(out / "tensorboard"))
    accumulator.Reload()
    assert "metrics/best_so_far" in accumulator.Tags()["scalars"]
    assert len(accumulator.Scalars("metrics/best_so_far")) == 2
    # env_steps, the step axis, is a column like the others (docs/runs.md: every column)
    assert [e.value for e in accumulator.Scalars("metrics/env_steps")] == env_steps(out)


def test_tensorboard_holds_the_config(tmp_path):
    pytest.importorskip("tensorboard")
    import json

    out = tmp_path / "run"
    assert main([*ARGS, "--log", "tensorboard", "--out", str(out)]) == 0
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    accumulator = EventAccumulator(str(out / "tensorboard"), size_guidance={"tensors": 0})
    accumulator.Reload()
    (event,) = accumulator.Tensors("config/text_summary")
    text = event.tensor_proto.string_val[0].decode()
    saved = json.loads((out / "config.json").read_text())["config"]
    assert json.loads(text) == json.loads(json.dumps(saved))  # the indented JSON, whole


@pytest.mark.parametrize(
    ("hidden", "missing"), [("tensorboard", "tensorboard"), ("torch", "torch")]
)
def test_tensorboard_names_the_missing_package(tmp_path, capsys, monkeypatch, hidden, missing):
    import sys

    monkeypatch.setitem(sys.modules, hidden, None)  # import raises ImportError
    out = tmp_path / "run"
    assert main([*ARGS, "--log", "tensorboard", "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [
        f"hyper-train: error: log: tensorboard needs torch and tensorboard, and {missing} is "
        "missing: pip install 'vivae-hyper[tensorboard]'"
    ]
    assert not out.exists()


def test_tensorboard_population_histogram_and_algorithm_columns(tmp_path):
    pytest.importorskip("tensorboard")
    out = tmp_path / "run"
    argv = ["--env", "CartPole-v1", "--algo", "neat", "--pop-size", "6", "--generations", "2"]
    assert main([*argv, "--log", "tensorboard", "--out", str(out)]) == 0
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    accumulator = EventAccumulator(str(out / "tensorboard"), size_guidance={"histograms": 0})
    accumulator.Reload()
    tags = accumulator.Tags()
    histograms = accumulator.Histograms("population/fitness")
    assert len(histograms) == 2 and histograms[0].histogram_value.num == 6
    metrics = (out / "metrics.csv").read_text().splitlines()
    columns = metrics[0].split(",")
    extra = [c for c in columns if c not in ("generation", "wall_time_s", "env_steps")]
    assert "species" in " ".join(extra)  # NEAT's own columns are logged too
    assert {f"metrics/{c}" for c in extra} <= set(tags["scalars"])
    steps = [int(r.split(",")[columns.index("env_steps")]) for r in metrics[1:]]
    assert [e.step for e in accumulator.Scalars("metrics/best_so_far")] == steps


def env_steps(out) -> list[int]:
    with open(out / "metrics.csv", newline="") as handle:
        return [int(row["env_steps"]) for row in csv.DictReader(handle)]


def wandb_records(path):
    """The protobuf records of a W&B run file (a LevelDB-style log of 32 KiB blocks after a
    7-byte header), as W&B's own sync reads them."""
    from wandb.proto import wandb_internal_pb2

    data = path.read_bytes()
    assert data[:4] == b":W&B"
    pos, block, chunks = 7, 32768, b""
    while pos + 7 <= len(data):
        left = block - pos % block
        if left < 7:  # a block's tail too short for a header is padding
            pos += left
            continue
        _, length, kind = struct.unpack("<IHB", data[pos : pos + 7])
        if kind == 0 and length == 0:
            pos += left
            continue
        chunks += data[pos + 7 : pos + 7 + length]
        pos += 7 + length
        if kind in (1, 4):  # a whole record, or a record's last chunk
            record = wandb_internal_pb2.Record()
            record.ParseFromString(chunks)
            chunks = b""
            yield record


def test_wandb_offline(tmp_path, monkeypatch):
    pytest.importorskip("wandb")
    monkeypatch.setenv("WANDB_MODE", "offline")
    monkeypatch.setenv("WANDB_SILENT", "true")
    out = tmp_path / "run"
    assert main([*ARGS, "--log", "wandb", "--out", str(out)]) == 0
    runs = list((out / "wandb").glob("offline-run-*"))
    assert len(runs) == 1
    logged = list(runs[0].glob("*.wandb"))
    assert logged and logged[0].stat().st_size > 0
    history = [
        {item.key or "/".join(item.nested_key): item.value_json for item in r.history.item}
        for r in wandb_records(logged[0])
        if r.WhichOneof("record_type") == "history"
    ]
    assert len(history) == 2 and all("metrics/best_so_far" in h for h in history)
    assert history[0]["population/fitness/_type"] == '"histogram"'
    assert [int(h["_step"]) for h in history] == env_steps(out)


def test_a_logger_must_be_known_and_installed(tmp_path, capsys, monkeypatch):
    out = tmp_path / "run"
    assert main([*ARGS, "--set", "log=[tensorboard, nope]", "--out", str(out)]) == 2
    assert "log: unknown logger 'nope'" in capsys.readouterr().err and not out.exists()
    import sys

    monkeypatch.setitem(sys.modules, "wandb", None)  # import raises ImportError
    assert main([*ARGS, "--log", "wandb", "--out", str(out)]) == 2
    assert "pip install 'vivae-hyper[wandb]'" in capsys.readouterr().err and not out.exists()


@pytest.fixture
def no_wandb_login(tmp_path, monkeypatch):
    """No W&B credentials anywhere, no terminal, nothing reaches the network: a home, W&B
    folders and netrc of the test's own, and stdin a pipe."""
    pytest.importorskip("wandb")
    import io
    import sys

    home = tmp_path / "home"
    home.mkdir()
    for name in ("WANDB_API_KEY", "WANDB_MODE", "WANDB_BASE_URL"):
        monkeypatch.delenv(name, raising=False)
    monkeypatch.setenv("HOME", str(home))
    monkeypatch.setenv("NETRC", str(home / ".netrc"))
    monkeypatch.setenv("WANDB_DIR", str(home))
    monkeypatch.setenv("WANDB_CONFIG_DIR", str(home / ".config"))
    monkeypatch.setenv("WANDB_SILENT", "true")
    monkeypatch.setattr(sys, "stdin", io.StringIO(""))
    return home


def test_wandb_without_a_login_is_refused_before_the_run_folder(
    tmp_path, capsys, monkeypatch, no_wandb_login
):
    out = tmp_path / "run"
    assert main([*ARGS, "--log", "wandb", "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("hyper-train: error: log: wandb has no login")
    assert "`wandb login`" in err[0] and "WANDB_MODE=offline" in err[0]
    assert not out.exists()
    monkeypatch.setenv("WANDB_MODE", "offline")  # the same --out then runs
    assert main([*ARGS, "--log", "wandb", "--out", str(out)]) == 0


def test_an_unknown_wandb_mode_is_refused_in_one_line(
    tmp_path, capsys, monkeypatch, no_wandb_login
):
    monkeypatch.setenv("WANDB_MODE", "bogus")
    out = tmp_path / "run"
    assert main([*ARGS, "--log", "wandb", "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [
        "hyper-train: error: log: wandb: WANDB_MODE=bogus is not a W&B mode; choose one of "
        "online, offline, disabled, dryrun, run, shared (offline keeps the run on disk)"
    ]
    assert not out.exists()


def test_a_wandb_login_passes_the_check(monkeypatch, no_wandb_login):
    from hyper_trainers.core.callbacks import WandbCallback

    netrc = no_wandb_login / ".netrc"
    netrc.write_text(f"machine api.wandb.ai\n  login user\n  password {'a' * 40}\n")
    netrc.chmod(0o600)
    WandbCallback.check()  # as `wandb login` leaves it
    netrc.unlink()
    monkeypatch.setenv("WANDB_API_KEY", "b" * 40)
    WandbCallback.check()


def test_loggers_are_not_part_of_the_run(tmp_path, capsys):
    pytest.importorskip("tensorboard")
    out = tmp_path / "run"
    assert main([*ARGS, "--out", str(out)]) == 0
    assert main(["--resume", str(out), "--generations", "3", "--log", "tensorboard"]) == 0
    assert (out / "tensorboard").exists()  # the resumed run logs; its identity is unchanged
    assert len((out / "metrics.csv").read_text().splitlines()) == 4
