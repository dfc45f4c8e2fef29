"""``hyper-train study --ray``: the runs as Ray tasks give exactly the local pool's results, even
when a worker dies mid-run, and bad Ray input is refused in one line."""

from __future__ import annotations

import csv
import functools
import json
import os
import re
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml

from hyper_trainers.cli import main
from hyper_trainers.core import ray_session
from hyper_trainers.core.ray_session import RaySessionError, check_shared_folder
from hyper_trainers.study.config import load_study
from hyper_trainers.study.runner import Job, StudyError, StudyState, plan, run_jobs_ray, train_job

TINY = {
    "name": "tiny-ray",
    "env": "CartPole-v1",
    "seeds": 2,
    "settings": [
        {"name": "cma", "algorithm": {"name": "cmaes", "pop_size": 6}, "generations": 4},
        {"name": "wide", "algorithm": {"name": "cmaes", "pop_size": 8}, "generations": 3},
    ],
}
VICTIM = "cma/seed-1"
#: columns that measure the machine, not the run
TIMES = {"wall_time_s", "mean_wall_time_s", "wall_time_per_generation_s"}


def rows(path: Path) -> list[dict[str, str]]:
    with path.open(newline="") as handle:
        return [{k: v for k, v in r.items() if k not in TIMES} for r in csv.DictReader(handle)]


def results(out: Path) -> dict[str, object]:
    """Everything a run leaves that must not depend on where it ran or whether it was killed."""
    state = json.loads((out / "study.json").read_text())
    return {
        "runs": {k: (r["status"], r["exit_status"]) for k, r in state["runs"].items()},
        **{
            str(p.parent.relative_to(out)): (
                rows(p),
                json.loads((p.parent / "best.json").read_text())["fitness"],
            )
            for p in sorted((out / "runs").glob("*/*/metrics.csv"))
        },
    }


def train_killed_once(marker: str, job: Job, resume: bool) -> int:
    """``hyper-train``, except that the worker running ``VICTIM`` SIGKILLs itself right after
    that run's first checkpoint, once (``marker`` holds the checkpointed generation)."""
    from hyper_trainers.runs.folder import RunFolder

    original = RunFolder.checkpoint

    def checkpoint(self: RunFolder, trainer: object) -> None:
        original(self, trainer)
        if self.path.as_posix().endswith(VICTIM) and not os.path.exists(marker):
            Path(marker).write_text(str(trainer.algorithm.generation))  # type: ignore[attr-defined]
            os.kill(os.getpid(), signal.SIGKILL)

    RunFolder.checkpoint = checkpoint  # type: ignore[method-assign]
    try:
        return train_job(job, resume)
    finally:
        RunFolder.checkpoint = original  # type: ignore[method-assign]


def descendants(pid: int) -> set[int]:
    """Every live process below ``pid`` (Ray's GCS, raylet and their workers)."""
    parents = {}
    for proc in Path("/proc").iterdir():
        try:
            stat = (proc / "stat").read_text()
        except (OSError, ValueError):
            continue
        if proc.name.isdigit():
            parents[int(proc.name)] = int(stat.rsplit(")", 1)[1].split()[1])
    found, frontier = set(), {pid}
    while frontier:
        frontier = {child for child, parent in parents.items() if parent in frontier} - found
        found |= frontier
    return found


def alive(pids: set[int]) -> set[int]:
    """Those of ``pids`` still running (not gone, not zombies)."""
    running = set()
    for pid in pids:
        try:
            state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
        except (OSError, IndexError):
            continue
        if state != "Z":
            running.add(pid)
    return running


@pytest.fixture(scope="module")
def config(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("study-ray") / "tiny.yaml"
    path.write_text(yaml.safe_dump(TINY))
    return path


@pytest.fixture(scope="module")
def local(config) -> Path:
    """The study on the local process pool: the results Ray must give."""
    out = config.parent / "local"
    assert main(["study", str(config), "--out", str(out), "--workers", "2", "--no-progress"]) == 0
    return out


@pytest.fixture(scope="module")
def ray_address():
    """One local Ray with 2 worker CPUs for the module; nothing of it is left afterwards."""
    ray = pytest.importorskip("ray")
    before = descendants(os.getpid())
    context = ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    started: set[int] = set()
    try:
        yield context.address_info["address"]
        started = descendants(os.getpid()) - before
    finally:
        ray.shutdown()
    assert started  # Ray's processes, found while it ran
    deadline = time.monotonic() + 120  # slack for a slow machine: it only bounds the wait
    while alive(started) and time.monotonic() < deadline:
        time.sleep(0.2)
    assert not alive(started), "Ray left processes behind"


@pytest.mark.slow
def test_ray_study_equals_the_local_pool(config, local, ray_address, capsys):
    out = config.parent / "ray"
    argv = ["study", str(config), "--ray", "--ray-address", ray_address, "--out", str(out)]
    assert main([*argv, "--no-progress"]) == 0
    assert "Ray tasks on 1 node(s), 2 at once" in capsys.readouterr().err
    assert results(out) == results(local)
    assert rows(out / "report" / "results.csv") == rows(local / "report" / "results.csv")
    session = json.loads((out / "study.json").read_text())["sessions"][-1]
    assert session["ray"] == ray_address and session["workers"] == 2
    assert not list(out.glob(".ray-probe-*"))


def assert_resumed_once(out: Path, generation: int) -> None:
    """The victim's log: its first command, then ``--resume`` from ``generation``."""
    assert 1 <= generation < 4  # killed mid-run, after its first checkpoint
    log = (out / "logs" / f"{VICTIM.replace('/', '-')}.log").read_text()
    commands = [line for line in log.splitlines() if line.startswith("# ")]
    assert len(commands) == 2 and "--resume" in commands[1], log
    assert f"resuming {out / 'runs' / VICTIM} at generation {generation}" in log


@pytest.mark.slow
@pytest.mark.parametrize("retries", [3, 0])
def test_a_killed_worker_continues_from_its_checkpoint(
    config, local, ray_address, tmp_path, retries
):
    """Ray re-runs the killed run's task, which continues from the checkpoint; without
    retries, the run stays unfinished and the next session continues it."""
    study = load_study(str(config))
    out = tmp_path / "killed"
    jobs = plan(study, out)
    marker = tmp_path / "killed-at"
    train = functools.partial(train_killed_once, str(marker))
    state = StudyState(out, study, quick=False)
    if retries:
        assert run_jobs_ray(jobs, state, train, workers=2, progress=False) == 0
    else:
        lost = rf"1 run\(s\) lost their Ray worker 1 time\(s\) \(first {VICTIM}: "
        with pytest.raises(StudyError, match=lost):
            run_jobs_ray(jobs, state, train, workers=2, progress=False, max_retries=0)
        assert sorted(state.data["runs"]) == sorted({j.key for j in jobs} - {VICTIM})
        state = StudyState(out, study, quick=False)  # the next session
        assert run_jobs_ray(jobs, state, train, workers=2, progress=False, max_retries=0) == 0
    assert_resumed_once(out, int(marker.read_text()))
    assert results(out) == results(local)


@pytest.mark.slow  # a Ray instance of its own
def test_storage_every_node_sees(ray_address, tmp_path, monkeypatch):
    assert check_shared_folder(tmp_path / "new") == 1
    assert list((tmp_path / "new").iterdir()) == []  # the probe files are gone
    monkeypatch.setattr(ray_session, "_read", lambda path: None)  # as if on a private disk
    with pytest.raises(RaySessionError, match="not shared with Ray node .*: it writes a file"):
        check_shared_folder(tmp_path / "other")


def test_ray_address_needs_ray(config, tmp_path, capsys):
    out = tmp_path / "out"
    assert main(["study", str(config), "--ray-address", "auto", "--out", str(out)]) == 2
    assert capsys.readouterr().err == "hyper-train: error: --ray-address needs --ray\n"
    assert not out.exists()


def test_ray_not_installed(config, tmp_path, capsys, monkeypatch):
    monkeypatch.setitem(sys.modules, "ray", None)  # import raises ImportError
    out = tmp_path / "out"
    assert main(["study", str(config), "--ray", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert 'needs Ray: pip install "vivae-hyper[ray]"' in err and err.count("\n") == 1, err
    assert not out.exists()


def study_with_address(config: Path, out: Path, address: str) -> subprocess.CompletedProcess:
    """``hyper-train study --ray --ray-address`` in a child (this process has a Ray running)."""
    cmd = [sys.executable, "-m", "hyper_trainers.cli", "study", str(config), "--out", str(out)]
    return subprocess.run(
        [*cmd, "--ray", "--ray-address", address], capture_output=True, text=True, timeout=300
    )


def test_an_address_that_does_not_answer(config, tmp_path):
    pytest.importorskip("ray")
    port = free_port()
    out = tmp_path / "out"
    proc = study_with_address(config, out, f"127.0.0.1:{port}")
    assert proc.returncode == 2
    assert proc.stderr.startswith(f"hyper-train: error: Ray at '127.0.0.1:{port}' does not answer")
    assert proc.stderr.count("\n") == 1, proc.stderr
    assert not out.exists()


@pytest.mark.slow
def test_an_address_that_accepts_but_is_not_ray(config, tmp_path):
    """A port that accepts connections and never speaks (about 40 s: one GCS attempt)."""
    pytest.importorskip("ray")
    with socket.socket() as server:
        server.bind(("0.0.0.0", 0))
        server.listen(8)
        port = server.getsockname()[1]
        out = tmp_path / "out"
        proc = study_with_address(config, out, f"127.0.0.1:{port}")
    assert proc.returncode == 2, proc.stderr
    ours = [line for line in proc.stderr.splitlines() if line.startswith("hyper-train")]
    assert len(ours) == 1, proc.stderr
    assert ours[0].startswith(f"hyper-train: error: cannot join Ray at '127.0.0.1:{port}': ")
    assert not out.exists()


def free_port() -> int:
    """A local port nothing listens on."""
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


def test_ray_client_and_ipv6_addresses_are_checked_too():
    ray = pytest.importorskip("ray")
    port = free_port()
    for address in (f"ray://127.0.0.1:{port}", f"[::1]:{port}"):
        with pytest.raises(RaySessionError, match=rf"Ray at '{re.escape(address)}' does not"):
            ray_session.check_address(ray, address)
    ray_session.check_address(ray, "not an address")  # left to ray.init to refuse
