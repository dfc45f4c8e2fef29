"""Checkpoints and ``--resume``: exact continuation, crash safety, refusal of bad checkpoints."""

from __future__ import annotations

import csv
import json
import os
import random
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from hyper_testing import metrics, requires_vivae

from hyper_trainers.algorithms import ALGORITHMS, CMAES, CMAESConfig, HyperGP, HyperGPConfig
from hyper_trainers.cli import main
from hyper_trainers.runs import atomic
from hyper_trainers.runs.checkpoint import FORMAT_VERSION, CheckpointError, read_checkpoint

CARTPOLE = ["--env", "CartPole-v1", "--algo", "cmaes", "--pop-size", "6", "--seed", "4"]
HYPERGP = ["--algo", "hypergp", "--pop-size", "4", "--set", "algorithm.offspring=4", "--seed", "2"]


def run(args: list[str], out: Path, generations: int) -> None:
    assert main([*args, "--generations", str(generations), "--out", str(out)]) == 0


def test_cmaes_restore_continues_exactly():
    def fresh() -> CMAES:
        return CMAES(5, CMAESConfig(), 6, np.random.default_rng(7))

    a, rng = fresh(), np.random.default_rng(0)
    for _ in range(4):
        a.tell(rng.normal(size=len(a.ask())))
    data, arrays = a.checkpoint()
    data = json.loads(json.dumps(data))  # what the JSON file gives back
    b = fresh()
    b.restore(data, arrays)
    assert b.generation == a.generation == 4
    assert (b.best.fitness, b.best.generation, b.best.index) == (
        a.best.fitness,
        a.best.generation,
        a.best.index,
    )
    np.testing.assert_array_equal(b.best.genotype, a.best.genotype)
    for _ in range(3):
        xa, xb = a.ask(), b.ask()
        np.testing.assert_array_equal(np.array(xa), np.array(xb))
        f = rng.normal(size=len(xa))
        a.tell(f)
        b.tell(f)
    with pytest.raises(RuntimeError, match="freshly built"):
        b.restore(data, arrays)


def test_hypergp_restore_continues_exactly():
    from hyper_trainers.core.substrate import layered_substrate

    substrate = layered_substrate(np.random.default_rng(0).normal(size=(4, 2)), [[0, 1], [1, 0]])

    def fresh() -> HyperGP:
        config = HyperGPConfig(offspring=5)
        return HyperGP.create(substrate, config, 5, np.random.default_rng(3))

    a, rng = fresh(), np.random.default_rng(1)
    for _ in range(3):
        a.tell(rng.normal(size=len(a.ask())))
    data, arrays = a.checkpoint()
    b = fresh()
    b.restore(json.loads(json.dumps(data)), arrays)
    assert b.best.genotype == a.best.genotype and b.best.fitness == a.best.fitness
    for _ in range(3):
        ga, gb = a.ask(), b.ask()
        assert ga == gb
        f = rng.normal(size=len(ga))
        a.tell(f)
        b.tell(f)


def test_resume_gives_the_uninterrupted_metrics(tmp_path):
    run(CARTPOLE, tmp_path / "whole", 8)
    run(CARTPOLE, tmp_path / "part", 3)
    assert main(["--resume", str(tmp_path / "part"), "--generations", "8"]) == 0
    assert metrics(tmp_path / "part") == metrics(tmp_path / "whole")
    a = json.loads((tmp_path / "whole" / "best.json").read_text())
    b = json.loads((tmp_path / "part" / "best.json").read_text())
    assert a == b
    # the checkpoint's arrays load without pickle and the JSON names its version and format
    data = json.loads((tmp_path / "part" / "checkpoint.json").read_text())
    assert data["format_version"] == FORMAT_VERSION and data["generation"] == 8
    with np.load(tmp_path / "part" / data["arrays"]["file"], allow_pickle=False) as npz:
        assert npz["population/sizes"].tolist() == [6] * 8


@pytest.mark.parametrize("algo", list(ALGORITHMS))
def test_every_algorithm_resumes_exactly(algo, tmp_path):
    args = ["--env", "CartPole-v1", "--algo", algo, "--pop-size", "6", "--seed", "5"]
    if algo == "hypergp":
        args += ["--set", "algorithm.offspring=6"]
    run(args, tmp_path / "whole", 4)
    run(args, tmp_path / "part", 2)
    assert main(["--resume", str(tmp_path / "part"), "--generations", "4"]) == 0
    assert metrics(tmp_path / "part") == metrics(tmp_path / "whole")
    whole = json.loads((tmp_path / "whole" / "best.json").read_text())
    assert json.loads((tmp_path / "part" / "best.json").read_text()) == whole


@requires_vivae
def test_hypergp_resume_on_vivae(tmp_path):
    run(HYPERGP, tmp_path / "whole", 3)
    run(HYPERGP, tmp_path / "part", 1)
    assert main(["--resume", str(tmp_path / "part"), "--generations", "3"]) == 0
    assert metrics(tmp_path / "part") == metrics(tmp_path / "whole")


def test_resume_of_a_finished_run_does_nothing_more(tmp_path, capsys):
    run(CARTPOLE, tmp_path / "run", 2)
    before = metrics(tmp_path / "run")
    assert main(["--resume", str(tmp_path / "run")]) == 0
    assert metrics(tmp_path / "run") == before
    assert "stopped by generations" in capsys.readouterr().out


class Crash(BaseException):
    """Stands for the process dying (not an Exception: nothing in the CLI catches it)."""


def test_a_crash_at_every_file_write_resumes_exactly(tmp_path, monkeypatch):
    """Die at the k-th rename of a run (the temp file half-written, never renamed), for every k:
    each time the run resumes and ends with the uninterrupted run's metrics."""
    generations = 3
    run(CARTPOLE, tmp_path / "whole", generations)
    expected = metrics(tmp_path / "whole")
    real_replace = os.replace
    calls = {"n": 0}

    def counting(src, dst):
        calls["n"] += 1
        real_replace(src, dst)

    monkeypatch.setattr(atomic.os, "replace", counting)
    run(CARTPOLE, tmp_path / "count", generations)
    total = calls["n"]
    assert total > 5 * generations

    for k in range(1, total + 1):
        out = tmp_path / f"crash{k}"
        calls["n"] = 0

        def dying(src, dst, k=k):
            calls["n"] += 1
            if calls["n"] == k:
                with open(src, "r+b") as handle:  # a torn write: half the bytes
                    handle.truncate(max(0, os.path.getsize(src) // 2))
                raise Crash
            real_replace(src, dst)

        monkeypatch.setattr(atomic.os, "replace", dying)
        with pytest.raises(Crash):
            run(CARTPOLE, out, generations)
        monkeypatch.setattr(atomic.os, "replace", real_replace)
        if not (out / "config.json").exists():
            continue  # died writing config.json: there is no run to resume
        assert main(["--resume", str(out)]) == 0, k
        assert metrics(out) == expected, k
        assert not list(out.rglob(".*.tmp"))


def test_sparse_checkpoints_resume_from_the_last_one(tmp_path, monkeypatch):
    """With --checkpoint-every 3 a crash in generation 5 resumes from generation 3 and recomputes
    the rest; the metrics are still the uninterrupted run's."""
    from hyper_trainers.core.trainer import Trainer

    run(CARTPOLE, tmp_path / "whole", 7)
    real_step = Trainer.step

    def crashing(self):
        if self.algorithm.generation == 5:
            raise Crash
        return real_step(self)

    monkeypatch.setattr(Trainer, "step", crashing)
    out = tmp_path / "sparse"
    with pytest.raises(Crash):
        run([*CARTPOLE, "--checkpoint-every", "3"], out, 7)
    monkeypatch.setattr(Trainer, "step", real_step)
    assert json.loads((out / "checkpoint.json").read_text())["generation"] == 3
    assert len(metrics(out)) == 5  # metrics.csv is ahead of the checkpoint
    assert main(["--resume", str(out)]) == 0
    assert metrics(out) == metrics(tmp_path / "whole")
    saved = json.loads((out / "config.json").read_text())
    assert saved["run"]["checkpoint_every"] == 3


@pytest.mark.slow
def test_sigkill_at_random_moments_then_resume(tmp_path):
    """A real process, killed by SIGKILL at random moments (checkpoint writes are most of a
    CartPole generation's time), resumed after each kill; finally identical to a clean run."""
    generations = 100
    args = [*CARTPOLE, "--generations", str(generations)]
    cmd = [sys.executable, "-m", "hyper_trainers.cli"]
    whole = tmp_path / "whole"
    subprocess.run([*cmd, *args, "--out", str(whole)], check=True, capture_output=True)
    with open(whole / "metrics.csv", newline="") as handle:
        duration = float(list(csv.DictReader(handle))[-1]["wall_time_s"])
    window = duration / 8  # each attempt gets at most an eighth of the run: several kills land
    out = tmp_path / "killed"
    rng = random.Random(11)
    kills = 0
    argv = [*args, "--out", str(out)]

    def stamp() -> int | None:
        try:
            return (out / "metrics.csv").stat().st_mtime_ns
        except FileNotFoundError:
            return None

    for _attempt in range(6):
        before = stamp()
        proc = subprocess.Popen([*cmd, *argv], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        deadline = time.monotonic() + 60
        # wait until this process has finished a generation: the kill lands inside the loop
        while stamp() == before and proc.poll() is None and time.monotonic() < deadline:
            time.sleep(0.002)
        time.sleep(rng.uniform(0.0, window))
        if proc.poll() is None:
            os.kill(proc.pid, signal.SIGKILL)
            kills += 1
        proc.wait()
        argv = ["--resume", str(out)]
        if proc.returncode == 0:
            break
    final = subprocess.run([*cmd, "--resume", str(out)], capture_output=True, text=True)
    assert final.returncode == 0, final.stderr
    assert kills >= 3
    assert metrics(out) == metrics(whole)


@pytest.fixture
def finished(tmp_path) -> Path:
    run(CARTPOLE, tmp_path / "run", 2)
    return tmp_path / "run"


def _resume_error(folder: Path, capsys) -> str:
    assert main(["--resume", str(folder)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("hyper-train: error: cannot resume")
    return err


def test_refuses_truncated_json(finished, capsys):
    path = finished / "checkpoint.json"
    path.write_text(path.read_text()[:100])
    err = _resume_error(finished, capsys)
    assert str(path) in err and "truncated or corrupt JSON" in err


def test_refuses_corrupt_arrays(finished, capsys):
    npz = next(finished.glob("checkpoint-*.npz"))
    payload = bytearray(npz.read_bytes())
    payload[len(payload) // 2] ^= 0xFF
    npz.write_bytes(bytes(payload))
    err = _resume_error(finished, capsys)
    assert str(npz) in err and "checksum" in err


def test_refuses_truncated_arrays(finished, capsys):
    npz = next(finished.glob("checkpoint-*.npz"))
    npz.write_bytes(npz.read_bytes()[:50])
    assert str(npz) in _resume_error(finished, capsys)


def test_refuses_foreign_and_newer_files(finished, capsys):
    path = finished / "checkpoint.json"
    data = json.loads(path.read_text())
    path.write_text(json.dumps({**data, "format": "something-else"}))
    assert "not a vivae-hyper checkpoint" in _resume_error(finished, capsys)
    path.write_text(json.dumps({**data, "format_version": FORMAT_VERSION + 1}))
    err = _resume_error(finished, capsys)
    assert str(path) in err and "newer" in err


def test_refuses_another_runs_checkpoint(tmp_path, finished, capsys):
    other = tmp_path / "other"
    run([*CARTPOLE[:-1], "5"], other, 2)  # another seed
    for f in finished.glob("checkpoint*"):
        f.unlink()
    for f in other.glob("checkpoint*"):
        shutil.copy(f, finished / f.name)
    capsys.readouterr()
    assert "belongs to another run" in _resume_error(finished, capsys)


def test_read_checkpoint_names_a_missing_file(tmp_path):
    with pytest.raises(CheckpointError, match="no checkpoint"):
        read_checkpoint(tmp_path)


def test_resume_refuses_other_flags_and_missing_runs(tmp_path, finished, capsys):
    assert main(["--resume", str(finished), "--seed", "3"]) == 2
    assert "--seed cannot be changed when resuming" in capsys.readouterr().err
    assert main(["--resume", str(tmp_path / "nope")]) == 2
    assert "nothing to resume" in capsys.readouterr().err


def test_resume_refuses_a_budget_below_what_is_done(tmp_path, capsys):
    out = tmp_path / "run"
    run(CARTPOLE, out, 4)
    config = (out / "config.json").read_bytes()
    before = metrics(out)
    capsys.readouterr()
    assert main(["--resume", str(out), "--generations", "2"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1, err
    assert f"cannot resume: '{out}' has done 4 generations, more than the budget of 2" in err
    assert "give it 4 or more" in err
    assert (out / "config.json").read_bytes() == config  # nothing rewritten
    assert metrics(out) == before
    assert main(["--resume", str(out), "--generations", "4"]) == 0  # its own budget: done


def test_resume_refuses_a_lost_checkpoint_json(finished, capsys):
    """checkpoint.json deleted, its arrays and the generations kept: not a run killed before
    its first checkpoint, so not started again (which wiped metrics.csv and the generations)."""
    before = metrics(finished)
    (finished / "checkpoint.json").unlink()
    err = _resume_error(finished, capsys)
    assert f"{finished / 'checkpoint.json'}: missing, yet the run was checkpointed" in err
    assert "generations/ up to 000001.json, checkpoint-000002.npz" in err
    assert metrics(finished) == before and (finished / "generations" / "000001.json").exists()
