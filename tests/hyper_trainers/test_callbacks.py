"""Logging beside metrics.csv: the end-of-run summary and optional TensorBoard scalars."""

from __future__ import annotations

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
