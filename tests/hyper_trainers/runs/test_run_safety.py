"""Nothing a careless user does loses data: folders claimed by one process at a time, files
readable as the umask says, SIGTERM stopping cleanly, untrusted checkpoint values refused."""

from __future__ import annotations

import contextlib
import errno
import json
import os
import signal
import stat
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import yaml
from hyper_testing import metrics

from hyper_trainers.cli import main
from hyper_trainers.runs import atomic
from hyper_trainers.runs.claim import LOCK_NAME, FolderBusy, FolderError, claim_folder
from hyper_trainers.training import open_run, train

CARTPOLE = ["--env", "CartPole-v1", "--algo", "cmaes", "--pop-size", "6", "--seed", "4"]
CLI = [sys.executable, "-m", "hyper_trainers.cli"]


def snapshot(folder: Path) -> dict[str, bytes]:
    return {
        str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()
    }


def run(out: Path, generations: int, *extra: str) -> None:
    assert main([*CARTPOLE, "--generations", str(generations), "--out", str(out), *extra]) == 0


@contextlib.contextmanager
def umask(mask: int):
    old = os.umask(mask)
    try:
        yield
    finally:
        os.umask(old)


# --- claims ---------------------------------------------------------------------------------


def test_a_second_claim_is_refused_and_touches_nothing(tmp_path):
    folder = tmp_path / "run"
    first = claim_folder(folder)
    (folder / "mine.txt").write_text("data")
    before = snapshot(folder)
    with pytest.raises(FolderBusy) as refused:
        claim_folder(folder)
    message = str(refused.value)
    assert str(folder) in message and f"PID {os.getpid()}" in message and "\n" not in message
    assert snapshot(folder) == before  # the lock file still names the holder
    first.release()
    assert not (folder / LOCK_NAME).exists() and (folder / "mine.txt").exists()
    claim_folder(folder).release()  # free again


def test_a_folder_this_process_holds_is_said_to_be_ours(tmp_path):
    """A run opened and not closed, or one another thread trains: not "another process" with
    our own PID."""
    config = {"env": {"id": "CartPole-v1"}, "algorithm": {"name": "cmaes", "pop_size": 4}}
    config = {**config, "generations": 1}
    out = tmp_path / "run"
    with open_run(config, out=out):
        with pytest.raises(FolderBusy) as refused:
            train(config, out=out)
    message = str(refused.value)
    assert f"run folder '{out}' is in use by this process (PID {os.getpid()}:" in message
    assert "another hyper-train process" not in message and "\n" not in message


def test_a_claim_on_a_file_or_under_a_file_is_refused(tmp_path):
    (tmp_path / "f").write_text("x")
    with pytest.raises(FolderError, match="is a file, not a folder"):
        claim_folder(tmp_path / "f")
    with pytest.raises(FolderError, match="cannot create run folder"):
        claim_folder(tmp_path / "f" / "run")
    assert (tmp_path / "f").read_text() == "x"


def test_a_released_claim_removes_the_folder_it_made_if_empty(tmp_path):
    claim_folder(tmp_path / "a" / "b").release()
    assert not (tmp_path / "a" / "b").exists()


def test_two_runs_racing_into_one_out(tmp_path):
    """Two real processes into one --out at once: one writes the folder, the other is refused
    in one line; the folder is one run's, and resumes as that run."""
    out = tmp_path / "x"
    procs = [
        subprocess.Popen(
            [*CLI, *CARTPOLE[:-1], str(seed), "--generations", "20", "--out", str(out)],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        for seed in (1, 2)
    ]
    results = [(p.wait(), p.communicate()[1]) for p in procs]
    codes = sorted(code for code, _ in results)
    assert codes == [0, 2], results
    err = next(e for code, e in results if code == 2)
    errors = [line for line in err.splitlines() if "error" in line]
    assert len(errors) == 1
    assert str(out) in errors[0]
    assert "in use by another hyper-train process (PID" in errors[0] or "not empty" in errors[0]
    seed = json.loads((out / "config.json").read_text())["seed"]
    assert json.loads((out / "best.json").read_text())["seed"] == seed
    assert json.loads((out / "checkpoint.json").read_text())["seed"] == seed
    assert not (out / LOCK_NAME).exists()


def test_a_held_run_is_not_started_nor_resumed_then_resumes_once_free(tmp_path, capsys):
    run(tmp_path / "whole", 4)
    out = tmp_path / "run"
    run(out, 2)
    before = snapshot(out)
    holder = claim_folder(out, create=False)
    capsys.readouterr()
    assert main(["--resume", str(out), "--generations", "4"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "in use by this process" in err  # the claim is ours
    assert str(out) in err
    assert main([*CARTPOLE, "--generations", "2", "--out", str(out)]) == 2
    assert "in use" in capsys.readouterr().err
    holder.release()
    assert snapshot(out) == before  # nothing of the holder's touched
    assert main(["--resume", str(out), "--generations", "4"]) == 0
    assert metrics(out) == metrics(tmp_path / "whole")


def test_a_held_study_folder_is_refused(tmp_path, capsys):
    study = tmp_path / "study.yaml"
    study.write_text(
        yaml.safe_dump(
            {
                "name": "one",
                "seeds": 1,
                "settings": [{"name": "c", "algorithm": {"name": "cmaes"}, "generations": 1}],
            }
        )
    )
    out = tmp_path / "s"
    with claim_folder(out, "study folder"):
        assert main(["study", str(study), "--out", str(out), "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and f"study folder '{out}' is in use" in err
    assert not out.exists()  # the holder made it and removed it, empty, on release


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes anywhere")
def test_an_unwritable_parent_is_one_line(tmp_path, capsys):
    parent = tmp_path / "ro"
    parent.mkdir()
    parent.chmod(0o500)
    try:
        assert main([*CARTPOLE, "--generations", "1", "--out", str(parent / "run")]) == 2
    finally:
        parent.chmod(0o700)
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "cannot create run folder" in err


# --- file modes -----------------------------------------------------------------------------


@pytest.mark.parametrize(("mask", "mode"), [(0o022, 0o644), (0o077, 0o600), (0o002, 0o664)])
def test_run_files_get_the_umasks_mode(tmp_path, mask, mode):
    with umask(mask):
        assert atomic.current_umask() == mask
        run(tmp_path / "run", 2)
        atomic.atomic_write_text(tmp_path / "one.txt", "x")
    files = [p for p in (tmp_path / "run").rglob("*") if p.is_file()]
    assert len(files) >= 8
    for path in [*files, tmp_path / "one.txt"]:
        assert stat.S_IMODE(path.stat().st_mode) == mode, path


def test_plots_get_the_umasks_mode(tmp_path):
    from hyper_trainers.runs.plots import plot_convergence

    run(tmp_path / "run", 2)
    with umask(0o022):
        out = plot_convergence([tmp_path / "run"], tmp_path / "c.png")
    assert stat.S_IMODE(Path(out).stat().st_mode) == 0o644


def test_a_failed_write_leaves_the_old_file_and_no_temp(tmp_path, monkeypatch):
    path = tmp_path / "f.json"
    atomic.atomic_write_json(path, {"a": 1})

    def full(_fd):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(atomic.os, "fsync", full)
    with pytest.raises(OSError, match="No space"):
        atomic.atomic_write_json(path, {"a": 2})
    assert json.loads(path.read_text()) == {"a": 1}
    assert [p.name for p in tmp_path.iterdir()] == ["f.json"]


def test_a_full_disk_mid_run_is_one_line_and_resumes(tmp_path, monkeypatch, capsys):
    from hyper_trainers.runs import folder as folder_module

    run(tmp_path / "whole", 4)
    out = tmp_path / "run"
    calls = {"n": 0}
    real = folder_module.write_population

    def fails_on_the_third(*args, **kwargs):
        calls["n"] += 1
        if calls["n"] == 3:
            raise OSError(errno.ENOSPC, "No space left on device")
        return real(*args, **kwargs)

    monkeypatch.setattr(folder_module, "write_population", fails_on_the_third)
    assert main([*CARTPOLE, "--generations", "4", "--out", str(out)]) == 1
    err = [line for line in capsys.readouterr().err.splitlines() if "error" in line]
    assert err == [
        "hyper-train: error: training failed: OSError: [Errno 28] No space left on device"
    ]
    monkeypatch.setattr(folder_module, "write_population", real)
    assert main(["--resume", str(out)]) == 0
    assert metrics(out) == metrics(tmp_path / "whole")


# --- SIGTERM --------------------------------------------------------------------------------


def test_sigterm_stops_a_run_cleanly_and_it_resumes_exactly(tmp_path):
    """A real run sent SIGTERM mid-run (generations of a slow env: about 0.1 s each) stops
    with one line and 143, and resumes to the uninterrupted run's metrics."""
    generations = 12
    args = ["--env", "slow_env:SlowSine-v0", "--set", "env.kwargs.delay=0.0005", "--algo"]
    args += ["cmaes", "--pop-size", "4", "--seed", "3", "--evaluator", "serial"]
    args += ["--generations", str(generations)]
    whole, out = tmp_path / "whole", tmp_path / "run"
    assert main([*args, "--out", str(whole)]) == 0
    here = str(Path(__file__).parents[1])  # slow_env
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([here, os.environ.get("PYTHONPATH", "")])}
    proc = subprocess.Popen(
        [*CLI, *args, "--out", str(out)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=env,
    )
    deadline = time.monotonic() + 60
    while not (out / "checkpoint.json").exists() and time.monotonic() < deadline:
        time.sleep(0.005)
    time.sleep(0.15)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 143, err
    last = [line for line in err.splitlines() if line.startswith("hyper-train:")][-1]
    assert "terminated (SIGTERM)" in last
    assert last.endswith(f"continue with: hyper-train --resume {out}")
    assert "Traceback" not in err
    assert 1 <= len(metrics(out)) < generations
    assert not (out / LOCK_NAME).exists()
    assert main(["--resume", str(out)]) == 0
    assert metrics(out) == metrics(whole)


# --- untrusted checkpoint values ------------------------------------------------------------


@pytest.fixture
def finished(tmp_path) -> Path:
    run(tmp_path / "run", 2)
    return tmp_path / "run"


def _edit(path: Path, change) -> None:
    data = json.loads(path.read_text())
    change(data)
    path.write_text(json.dumps(data))


def _refused(folder: Path, capsys, *names: str) -> str:
    before = metrics(folder)
    assert main(["--resume", str(folder), "--generations", "3"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("hyper-train: error: "), err
    for name in names:
        assert name in err, err
    assert metrics(folder) == before  # nothing written from a refused checkpoint
    return err


def _set(*keys, value):
    def change(data):
        for key in keys[:-1]:
            data = data[key]
        data[keys[-1]] = value

    return change


@pytest.mark.parametrize(
    ("keys", "value", "field"),
    [
        (("records", 1, "best_fitness"), "abc", "records[1].best_fitness"),
        (("records", 0, "evaluations"), -3, "records[0].evaluations"),
        (("records", 1, "generation"), 5, "records[1].generation"),
        (("records",), "x", "records"),
        (("records", 0), [1, 2], "records[0]"),
        (("generation",), "2", "generation"),
        (("seed",), 1.5, "seed"),
        (("evaluations",), True, "evaluations"),
        (("wall_time_s",), "soon", "wall_time_s"),
        (("algorithm",), [], "algorithm"),
        (("algorithm", "generation"), 7, "algorithm.generation"),
        (("algorithm", "best"), "x", "algorithm.best"),
        (("algorithm", "best", "fitness"), "abc", "algorithm.best.fitness"),
        (("algorithm", "best", "generation"), 99, "algorithm.best.generation"),
        (("algorithm", "best", "genotype"), "abc", "algorithm.best"),
        (("algorithm", "algorithm"), 3, "algorithm.algorithm"),
        (("algorithm", "algorithm", "rng"), "abc", "checkpoint.json"),
        (("arrays", "file"), "../../etc/passwd", "arrays.file"),
    ],
)
def test_refuses_a_bad_checkpoint_value(finished, capsys, keys, value, field):
    path = finished / "checkpoint.json"
    _edit(path, _set(*keys, value=value))
    err = _refused(finished, capsys, str(path), field)
    assert "Traceback" not in err


def test_refuses_another_algorithms_state_under_a_forged_run_hash(tmp_path, capsys):
    """The checkpoint of a HyperNEAT run with its run hash set to a CMA-ES run's."""
    cmaes, neat = tmp_path / "cmaes", tmp_path / "neat"
    run(cmaes, 2)
    args = ["--env", "CartPole-v1", "--algo", "neat", "--pop-size", "6", "--seed", "4"]
    assert main([*args, "--generations", "2", "--out", str(neat)]) == 0
    run_id = json.loads((cmaes / "checkpoint.json").read_text())["run"]
    for f in cmaes.glob("checkpoint*"):
        f.unlink()
    for f in neat.glob("checkpoint*"):
        (cmaes / f.name).write_bytes(f.read_bytes())
    _edit(cmaes / "checkpoint.json", _set("run", value=run_id))
    capsys.readouterr()
    _refused(cmaes, capsys, "checkpoint.json")


def _rewrite_arrays(folder: Path, change) -> None:
    """Replace the checkpoint's arrays (and their checksum, as a careful forger would)."""
    import hashlib
    import io

    path = folder / "checkpoint.json"
    data = json.loads(path.read_text())
    npz = folder / data["arrays"]["file"]
    with np.load(npz) as loaded:
        arrays = {k: loaded[k] for k in loaded.files}
    change(arrays)
    buffer = io.BytesIO()
    np.savez(buffer, **arrays)
    npz.write_bytes(buffer.getvalue())
    data["arrays"]["sha256"] = hashlib.sha256(buffer.getvalue()).hexdigest()
    data["arrays"]["keys"] = sorted(arrays)
    path.write_text(json.dumps(data))


@pytest.mark.parametrize(
    ("change", "problem"),
    [
        (lambda a: a.update({"population/sizes": np.array([6, 6, 6])}), "population/sizes"),
        (lambda a: a.update({"population/sizes": np.array([6.0, 6.0])}), "population/sizes"),
        (lambda a: a.update({"population/fitness": np.zeros(5)}), "population/fitness"),
        (lambda a: a.update({"population/fitness": np.array(["a"] * 12)}), "numeric"),
        (lambda a: a.pop("population/sizes"), "population/sizes"),
        (lambda a: a.update({"algorithm/mean": np.zeros(3)}), "checkpoint.json"),
    ],
)
def test_refuses_bad_checkpoint_arrays(finished, capsys, change, problem):
    _rewrite_arrays(finished, change)
    _refused(finished, capsys, problem)


@pytest.mark.parametrize(
    ("change", "field"),
    [
        (_set("run", value="x"), "'run'"),
        (_set("run", "checkpoint_every", value="abc"), "run.checkpoint_every"),
        (_set("run", "checkpoint_every", value=-1), "run.checkpoint_every"),
        (_set("config", "algorithm", value="cmaes"), "config.algorithm"),
        (_set("config", "seed", value="four"), "seed"),
    ],
)
def test_refuses_a_bad_config_json_value(finished, capsys, change, field):
    path = finished / "config.json"
    _edit(path, change)
    _refused(finished, capsys, str(path), field)


def test_resume_drops_the_arrays_of_an_interrupted_checkpoint(finished):
    """Ctrl-C between a checkpoint's .npz and its checkpoint.json leaves an unnamed .npz."""
    orphan = finished / "checkpoint-000003.npz"
    orphan.write_bytes(b"half")
    assert main(["--resume", str(finished)]) == 0
    assert sorted(p.name for p in finished.glob("checkpoint-*")) == ["checkpoint-000002.npz"]
