"""``hyper-train study CONFIG``: every run of a study, in parallel and resumable, then its report.

Each run is an ordinary run of :func:`hyper_trainers.training.train` (the config a user would
give ``hyper-train``, so ``replay``, ``plot`` and ``show`` work on it) in
``OUT/runs/<setting>/seed-<k>``, its output in ``OUT/logs``. Runs go to a process pool, one
run per core and the longest first: for many small runs that uses the cores better than
splitting each generation (no per-generation IPC, and each run stays bit-for-bit what a serial
run gives). Every worker runs with one BLAS and one torch
thread.

With ``--ray`` (:func:`run_jobs_ray`) the runs are Ray tasks instead, one run per task, on a local
Ray or a cluster whose nodes share the study folder; Ray re-runs a task whose worker or node
died, and the re-run continues from the run's checkpoint, so the results are the local pool's.

``OUT/study.json`` records the study and which runs finished; a study file that gained settings
or seeds keeps the runs it had (:func:`carried_over`). Running the same command again
after an interruption (Ctrl-C, a killed worker, a reboot) skips finished runs, continues evolution
runs from their checkpoints (exactly: a resumed run equals an uninterrupted one) and restarts
unfinished runs of kinds that cannot resume (PPO); a run folder it would count or continue
must first hold the run its setting and seed define (:func:`check_run_folders`). Then come the
transfer experiment (:mod:`hyper_trainers.study.transfer`) and the report
(:mod:`hyper_trainers.study.report`).
"""

from __future__ import annotations

import contextlib
import json
import os
import shutil
import sys
import time
import traceback
from collections.abc import Callable, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass
from multiprocessing import get_context
from pathlib import Path
from typing import Any

from tqdm import tqdm

from hyper_trainers import training
from hyper_trainers.core import untrusted
from hyper_trainers.core.evaluators.base import CORES_VARIABLE
from hyper_trainers.core.interrupts import (
    INTERRUPTED,
    TERMINATED,
    interrupted_status,
    sigterm_interrupts,
)
from hyper_trainers.core.ray_session import import_ray
from hyper_trainers.core.typed_config import merge, nest, parse_override
from hyper_trainers.runs.atomic import atomic_write_json
from hyper_trainers.runs.checkpoint import CheckpointError
from hyper_trainers.runs.saved import RunFolderError, read_config
from hyper_trainers.study.behaviour import check_behaviour
from hyper_trainers.study.config import (
    SettingSpec,
    StudySpec,
    run_folder,
    run_key,
)
from hyper_trainers.training import BAD_INPUT, kind_for, summary
from hyper_trainers.version import PACKAGE, __version__

PROG = "hyper-train study"
#: rough seconds per unit of budget, only to start the longest runs first
_SECONDS_PER_GENERATION = 0.3
_SECONDS_PER_PPO_STEP = 1 / 4000
_SECONDS_PER_EVOLUTION_STEP = 1 / 350_000
_THREAD_VARIABLES = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")
#: a run's bad input or unreadable checkpoint: reported in one line, the study goes on
_RUN_INPUT_ERRORS: tuple[type[Exception], ...] = (*BAD_INPUT, CheckpointError)
#: how often a study rebuilds its pool after a worker process died
MAX_POOL_RESTARTS = 3


class StudyError(Exception):
    """Bad study input or output folder; reported in one line with exit status 2."""


@dataclass(frozen=True)
class Job:
    """One run of a study: its config (plain data), folder and log."""

    setting: str
    seed: int
    config: dict[str, Any]
    folder: str
    log: str
    resumable: bool
    cost: float

    @property
    def key(self) -> str:
        return run_key(self.setting, self.seed)


#: runs one job in this (worker) process, its output already going to the job's log; returns
#: the run's exit status (``hyper-train``'s: 0 done, 1 failed, 2 bad input, 130/143 stopped)
Train = Callable[[Job, bool], int]


def run_data(study: StudySpec, setting: SettingSpec, seed: int, folder: Path) -> dict[str, Any]:
    """The config of one run, as plain data: the study's env, the setting's algorithm, budget,
    env arguments and further keys, the seed and the folder. Values go through ``--set``'s
    parsing (JSON in, YAML out), so a study's run equals the same run typed on the command
    line."""
    kind = kind_for(setting.algo)
    data: dict[str, Any] = {
        "env": {"id": study.env},
        "algorithm": {"name": setting.algo},
        "seed": seed,
        "out": str(folder),
        **kind.budget(setting.generations, setting.env_steps),
    }
    options = {k: v for k, v in setting.algorithm.items() if k != "name"}
    overrides = {
        **{f"algorithm.{k}": v for k, v in options.items()},
        **{f"env.kwargs.{k}": v for k, v in study.env_kwargs_of(setting).items()},
        **setting.set,
    }
    for key, value in overrides.items():
        path, parsed = parse_override(f"{key}={json.dumps(value)}")
        data = merge(data, nest(path, parsed))
    return data


def _cost(study: StudySpec, setting: SettingSpec) -> float:
    kwargs = study.env_kwargs_of(setting)
    grid = kwargs.get("sensor_grid")
    scale = 1.0 if grid is None else max(1.0, (grid[0] * grid[1] / 15) ** 0.5)
    if not kind_for(setting.algo).counts_generations:  # a gradient learner's env steps
        return float(setting.env_steps or 0) * _SECONDS_PER_PPO_STEP
    if setting.generations is not None:  # a generation's episodes are as long as the env's
        episodes = setting.set.get("env.episodes", 1)
        episodes = episodes if isinstance(episodes, int) and episodes > 0 else 1
        episode = kwargs.get("max_episode_steps", 1000) / 1000 * episodes
        return setting.generations * _SECONDS_PER_GENERATION * scale * episode
    return float(setting.env_steps or 0) * _SECONDS_PER_EVOLUTION_STEP * scale


def plan(study: StudySpec, out: Path) -> list[Job]:
    """Every run of the study, longest first."""
    jobs = []
    for setting in study.settings:
        for seed in range(study.seeds_of(setting)):
            folder = run_folder(out, setting.name, seed)
            jobs.append(
                Job(
                    setting.name,
                    seed,
                    run_data(study, setting, seed, folder),
                    str(folder),
                    str(out / "logs" / f"{setting.name}-seed-{seed}.log"),
                    kind_for(setting.algo).resumable,
                    _cost(study, setting),
                )
            )
    return sorted(jobs, key=lambda j: -j.cost)


def _error_of(data: dict[str, Any]) -> str | None:
    try:
        training.check(data)
    except _RUN_INPUT_ERRORS as error:
        return str(error)
    return None


def validate(study: StudySpec, out: Path) -> None:
    """Check every setting as its runs will be checked (seed 0), so a bad key fails before
    any run; a setting in the transfer experiment at each of its sensor grids too, and the
    behaviour measures' scenario against the settings' (:func:`behaviour.check_behaviour`)."""
    check_behaviour(study)
    transfer = study.transfer
    for setting in study.settings:
        data = run_data(study, setting, 0, run_folder(out, setting.name, 0))
        grids = transfer.grids if transfer and setting.name in transfer.settings else ()
        error, where = _error_of(data), ""
        for grid in () if error else grids:  # the transfer experiment needs each grid to work
            error = _error_of(merge(data, nest(["env", "kwargs", "sensor_grid"], list(grid))))
            if error:
                where = f" at sensor grid {list(grid)}"
                break
        if error:
            raise StudyError(f"setting '{setting.name}'{where}: {error}")


#: a run config's keys that say where a run is and what it reports, not which run it is
_NOT_THE_RUN = ("out", "log")


def _flat(data: Any, prefix: str = "") -> dict[str, Any]:
    """A config's values by dotted key, as JSON has them (a tuple and a list are one value)."""
    if isinstance(data, dict):
        return {k: v for key, sub in data.items() for k, v in _flat(sub, f"{prefix}{key}.").items()}
    return {prefix[:-1]: json.loads(json.dumps(data))}


def _run_values(typed: Any) -> dict[str, Any]:
    """What makes a typed, resolved run config the run it is: every value, budget included,
    but where it is and its loggers."""
    return {k: v for k, v in _flat(typed.to_dict()).items() if k.split(".")[0] not in _NOT_THE_RUN}


def _held(job: Job, finished: bool) -> dict[str, Any]:
    """The run that the job's folder holds, from its ``config.json``."""
    path = Path(job.folder) / "config.json"
    what = "finished" if finished else "started"
    try:
        return _run_values(training.config_from_dict(read_config(path)["config"]))
    except RunFolderError as error:
        raise StudyError(f"run {job.key} {what} before, but {error}") from None
    except _RUN_INPUT_ERRORS as error:
        raise StudyError(f"run {job.key}: '{path}': {error}") from None


def _differences(held: dict[str, Any], defined: dict[str, Any]) -> list[str]:
    """Each key whose value differs (the algorithm's name first), in words."""
    keys = sorted(held.keys() | defined.keys(), key=lambda k: (k != "algorithm.name", k))
    shown = [
        (k, *(json.dumps(d[k]) if k in d else "absent" for d in (held, defined))) for k in keys
    ]
    return [
        f"{k} is {there} there, {setting} in the setting"
        for k, there, setting in shown
        if there != setting
    ]


def check_run_folders(jobs: Sequence[Job], state: StudyState) -> list[str]:
    """Every run folder the study counts as finished, or would continue, holds the run its
    setting and seed define (its config resolved, budget included; not where it is or its
    loggers): StudyError naming the folder and the first difference otherwise. A setting's
    config is resolved once (its env read), at its first such run: resolving reads the env
    and the algorithm, never the seed. A finished run whose folder is gone altogether holds
    nothing to lose: it is no longer counted as finished, and runs again (returns their
    keys)."""
    defined: dict[str, dict[str, Any]] = {}
    gone: list[str] = []
    for job in jobs:
        folder, finished = Path(job.folder), state.done(job)
        if finished and not folder.exists():
            state.forget(job.key)
            gone.append(job.key)
            continue
        if not finished and not (job.resumable and (folder / "config.json").exists()):
            continue  # nothing of it counts: the run starts afresh (:func:`_run_job`)
        if job.setting not in defined:
            try:
                defined[job.setting] = _run_values(training.check(job.config))
            except _RUN_INPUT_ERRORS as error:
                raise StudyError(f"setting '{job.setting}': {error}") from None
        held = _held(job, finished)
        differences = _differences(held, {**defined[job.setting], "seed": job.seed})
        if not differences:
            continue
        more = f" (and {len(differences) - 1} more key(s))" if len(differences) > 1 else ""
        raise StudyError(
            f"run {job.key}: '{folder}' holds a {'finished' if finished else 'stopped'} "
            f"{held.get('algorithm.name')} run, not the run setting '{job.setting}' defines for "
            f"seed {job.seed}: {differences[0]}{more}; move that folder away to run it anew"
        )
    return gone


def _say(message: str) -> None:
    print(f"hyper-train: {message}", file=sys.stderr)


def train_job(job: Job, resume: bool) -> int:
    """One run, as ``hyper-train`` runs it (SIGTERM stops it as Ctrl-C does): a new run from
    the job's config, or the run in its folder continued from its checkpoint."""
    with sigterm_interrupts():
        try:
            if resume:
                result = training.resume(job.folder, say=_say)
            else:
                result = training.train(job.config, say=_say)
        except KeyboardInterrupt as interrupt:
            return interrupted_status(interrupt)
        except _RUN_INPUT_ERRORS as error:
            print(f"hyper-train: error: {error}", file=sys.stderr)
            return 2
    headline, details = summary(result, kind_for(job.config["algorithm"]["name"]))
    print(details, file=sys.stderr)
    print(headline)
    return 0


#: in a pool's worker process: the exit status (130, 143) of a run that Ctrl-C or SIGTERM
#: stopped here. The study is stopping then, and the pool hands its workers the jobs already
#: queued for them, which cancelling cannot take back: they must not start.
_stopped_with: int | None = None


def _run_pool_job(job: Job, train: Train) -> tuple[str, int, float]:
    """:func:`_run_job` in a process pool's worker; once a run was interrupted in this process,
    a job is returned unstarted, with that run's status. (Ray starts no task after an
    interruption: it cancels the pending ones.)"""
    global _stopped_with
    if _stopped_with is not None:
        return job.key, _stopped_with, 0.0
    key, status, seconds = _run_job(job, train)
    if status in (INTERRUPTED, TERMINATED):
        _stopped_with = status
    return key, status, seconds


def _run_job(job: Job, train: Train) -> tuple[str, int, float]:
    """Run one job in this (worker) process, its output going to the job's log."""
    folder = Path(job.folder)
    resume = False
    if folder.exists():
        if not job.resumable or not (folder / "config.json").exists():
            shutil.rmtree(folder)  # it cannot resume, or a folder without config holds nothing
        else:
            resume = True
    Path(job.log).parent.mkdir(parents=True, exist_ok=True)
    start = time.perf_counter()
    cut = _ends_mid_line(job.log)  # a worker killed mid-line (a progress bar) left it open
    with open(job.log, "a", encoding="utf-8") as log:
        if cut:
            print(file=log)
        # as on the command line: hyper-train --resume FOLDER continues it, too
        what = f"hyper-train --resume {folder}" if resume else f"config {json.dumps(job.config)}"
        print(f"# {time.strftime('%Y-%m-%d %H:%M:%S')} {job.key}: {what}", file=log)
        log.flush()
        with contextlib.redirect_stdout(log), contextlib.redirect_stderr(log):
            try:
                status = train(job, resume)
            except KeyboardInterrupt:
                status = INTERRUPTED
            except BaseException:  # an unexpected failure: keep the traceback in the log
                traceback.print_exc()
                status = 1
    return job.key, status, time.perf_counter() - start


def _ends_mid_line(path: str) -> bool:
    try:
        with open(path, "rb") as log:
            log.seek(-1, os.SEEK_END)
            return log.read(1) != b"\n"
    except OSError:  # no log yet, or an empty one
        return False


def carried_over(
    out: Path, saved: dict[str, Any], study: StudySpec
) -> tuple[dict[str, Any], list[str]]:
    """The runs of ``saved`` (a ``study.json``) that ``study`` keeps, and what changed, when the
    study file has changed since: a study grows (new settings, more seeds) without re-running
    what it has. A setting's runs are kept where its runs' configs are the same as before
    (labels, the target, the compared pairs and the report's other keys never matter). A
    setting whose runs would differ, or whose folder the old study does not account for, is
    refused while its folder exists: its runs, finished or not, belong to the other config,
    and a resumed run would continue that one."""
    try:
        old = StudySpec.from_dict(saved["study"])
    except (KeyError, TypeError, ValueError):  # ConfigError too
        raise StudyError(f"'{out}' holds a study we cannot read; choose --out") from None
    before = {s.name: s for s in old.settings}
    runs: dict[str, Any] = {}
    changes: list[str] = []
    for setting in study.settings:
        first = run_folder(out, setting.name, 0)
        folder = first.parent
        previous = before.get(setting.name)
        if previous is None or run_data(old, previous, 0, first) != run_data(
            study, setting, 0, first
        ):
            if folder.exists():
                why = "the study folder has no record of it"
                why = "its runs' config changed" if previous else why
                raise StudyError(
                    f"setting '{setting.name}': {why}, and '{folder}' holds its old runs; "
                    "choose --out, or move that folder away to run the setting anew"
                )
            changes.append(f"{'changed' if previous else 'new'} setting '{setting.name}'")
            continue
        keys = {run_key(setting.name, seed) for seed in range(study.seeds_of(setting))}
        runs.update({k: v for k, v in saved.get("runs", {}).items() if k in keys})
        if study.seeds_of(setting) > old.seeds_of(previous):
            changes.append(
                f"'{setting.name}': seeds {old.seeds_of(previous)} → {study.seeds_of(setting)}"
            )
    gone = sorted(before.keys() - {s.name for s in study.settings})
    changes += [f"setting '{name}' no longer in the study (its runs stay on disk)" for name in gone]
    return runs, changes


class StudyState:
    """``OUT/study.json``: the study, the versions, and every finished run (main process only).
    ``changes``: what changed in the study file since the folder was written (see
    :func:`carried_over`)."""

    def __init__(self, out: Path, study: StudySpec, quick: bool) -> None:
        self.path = out / "study.json"
        self.changes: list[str] = []
        self._session_start: float | None = None  # perf_counter at begin_session
        self.data: dict[str, Any] = {
            "package": PACKAGE,
            "version": __version__,
            "study": study.to_dict(),
            "identity": study.identity(),
            "quick": quick,
            "runs": {},
            "sessions": [],
        }
        if self.path.exists():
            try:
                saved = untrusted.load_path(self.path)
            except (OSError, ValueError) as error:
                raise StudyError(f"cannot read '{self.path}': {error}") from None
            runs = saved.get("runs", {})
            if saved.get("identity") != study.identity():
                runs, self.changes = carried_over(out, saved, study)
            self.data["runs"] = runs
            self.data["sessions"] = saved.get("sessions", [])
            if "registered" in saved:
                self.data["registered"] = saved["registered"]

    def done(self, job: Job) -> bool:
        return self.data["runs"].get(job.key, {}).get("status") == "done"

    def forget(self, key: str) -> None:
        """The run ``key`` no longer counts as finished (its folder is gone)."""
        self.data["runs"].pop(key, None)

    def record(self, key: str, status: int, seconds: float) -> None:
        entry = self.data["runs"].get(key, {"wall_time_s": 0.0})
        entry["wall_time_s"] = float(entry.get("wall_time_s", 0.0)) + seconds
        interrupted = status in (INTERRUPTED, TERMINATED)
        entry["status"] = "done" if status == 0 else ("interrupted" if interrupted else "failed")
        entry["exit_status"] = status
        self.data["runs"][key] = entry
        self._clock_session()
        self.save()

    def begin_session(self, session: dict[str, Any]) -> None:
        """A session of runs starts: its record (``session`` and its wall time so far) is kept
        up to date with every finished run, so a study killed outright still counts it."""
        self._session_start = time.perf_counter()
        if not self.data["sessions"]:  # the first: what the study declared before any run
            study = self.data["study"]
            self.data["registered"] = {k: study.get(k) for k in ("primary", "family")}
        self.data["sessions"].append({**session, "wall_time_s": 0.0})
        self.save()

    def end_session(self) -> None:
        """The session's last wall time; it is over."""
        self._clock_session()
        self._session_start = None
        self.save()

    def _clock_session(self) -> None:
        if self._session_start is not None:
            elapsed = time.perf_counter() - self._session_start
            self.data["sessions"][-1]["wall_time_s"] = elapsed

    def save(self) -> None:
        self.path.parent.mkdir(parents=True, exist_ok=True)
        atomic_write_json(self.path, self.data)


def run_jobs(
    jobs: Sequence[Job],
    state: StudyState,
    workers: int,
    train: Train = train_job,
    progress: bool = True,
) -> int:
    """Run the unfinished jobs on ``workers`` processes; returns how many failed.

    ``train(job, resume)`` runs one job in a worker and returns its exit status (default
    :func:`train_job`); it must be a module-level function, which the spawned workers import
    by name.

    A worker process that dies (killed, out of memory) breaks the pool: the pool is rebuilt, up
    to ``MAX_POOL_RESTARTS`` times, and the runs it was running continue from their checkpoints.
    """
    todo = [j for j in jobs if not state.done(j)]
    failed: set[str] = set()
    if not todo:
        return 0
    for variable in _THREAD_VARIABLES:  # spawned workers inherit these before numpy loads
        os.environ.setdefault(variable, "1")
    bar = _progress_bar(jobs, todo, progress)
    restarts = 0
    try:
        while True:
            remaining = [j for j in todo if not state.done(j) and j.key not in failed]
            if not remaining or not _run_pool(remaining, state, workers, train, failed, bar):
                break
            restarts += 1
            if restarts > MAX_POOL_RESTARTS:
                raise StudyError(
                    f"worker processes died {restarts} times; the finished runs are kept: "
                    "run the same command to resume"
                )
            bar.write(
                f"{PROG}: a worker process died; restarting the pool ({restarts}/"
                f"{MAX_POOL_RESTARTS}); its runs continue from their checkpoints",
                file=sys.stderr,
            )
    finally:
        bar.close()
    return len(failed)


def _run_pool(
    jobs: Sequence[Job], state: StudyState, workers: int, train: Train, failed: set[str], bar: Any
) -> bool:
    """Run ``jobs`` on one pool; True if the pool broke (a worker died) before the end."""
    pool = ProcessPoolExecutor(max_workers=min(workers, len(jobs)), mp_context=get_context("spawn"))
    try:
        pending: dict[Future[tuple[str, int, float]], Job] = {
            pool.submit(_run_pool_job, j, train): j for j in jobs
        }
        while pending:
            finished, _ = wait(pending, return_when=FIRST_COMPLETED)
            for future in finished:
                job = pending.pop(future)
                try:
                    result = future.result()
                except BrokenProcessPool:
                    return True
                _record(job, result, state, failed, bar)
        return False
    finally:
        pool.shutdown(wait=True, cancel_futures=True)


def _progress_bar(jobs: Sequence[Job], todo: Sequence[Job], progress: bool) -> Any:
    return tqdm(
        total=len(jobs),
        initial=len(jobs) - len(todo),
        desc="study",
        unit="run",
        file=sys.stderr,
        disable=not progress,
        dynamic_ncols=True,
    )


def _record(
    job: Job, result: tuple[str, int, float], state: StudyState, failed: set[str], bar: Any
) -> None:
    """A finished run, whichever backend ran it: into the state file and the progress bar."""
    key, status, seconds = result
    state.record(key, status, seconds)
    if status != 0:
        failed.add(key)
        bar.write(f"{PROG}: {key} failed (exit {status}); see {job.log}", file=sys.stderr)
    bar.set_postfix_str(f"{key} {seconds:.0f} s", refresh=False)
    bar.update(1)


def run_jobs_ray(
    jobs: Sequence[Job],
    state: StudyState,
    train: Train = train_job,
    workers: int | None = None,
    progress: bool = True,
    max_retries: int = MAX_POOL_RESTARTS,
) -> int:
    """Run the unfinished jobs as Ray tasks, one run per task; returns how many failed.

    Ray must be initialised, and the job folders absolute paths on storage every node sees
    (:func:`hyper_trainers.core.ray_session.check_shared_folder`). Each task takes one CPU;
    at most ``workers`` run at once (None: as many as the cluster schedules), longest first.
    ``train`` is sent to the workers by reference, so it must be importable there.

    A task whose worker process or node dies is re-run by Ray, up to ``max_retries`` times,
    and :func:`_run_job` continues the run from its checkpoint: the results are the local
    pool's. A run that loses its worker more often stays unfinished for the next session.
    """
    todo = [j for j in jobs if not state.done(j)]
    if not todo:
        return 0
    ray = import_ray(f"{PROG} --ray")
    threads = {variable: os.environ.get(variable, "1") for variable in _THREAD_VARIABLES}
    threads[CORES_VARIABLE] = "1"  # a run is one task on one CPU: `auto` evaluates serially
    task = ray.remote(
        num_cpus=1,
        max_retries=max_retries,
        retry_exceptions=False,
        runtime_env={"env_vars": threads},  # one BLAS thread, as in the local pool's workers
    )(_run_job)
    failed: set[str] = set()
    lost: list[str] = []
    queue: list[Job] = list(todo)
    pending: dict[Any, Job] = {}
    bar = _progress_bar(jobs, todo, progress)
    try:
        while queue or pending:
            while queue and len(pending) < (workers or len(todo)):
                job = queue.pop(0)
                pending[task.remote(job, train)] = job
            ready, _ = ray.wait(list(pending), num_returns=1)
            for ref in ready:
                job = pending.pop(ref)
                try:
                    result = ray.get(ref)
                except ray.exceptions.RayError as error:  # its worker died too often
                    lost.append(f"{job.key}: {str(error).strip().splitlines()[0]}")
                    bar.write(f"{PROG}: {lost[-1]}", file=sys.stderr)
                    continue
                _record(job, result, state, failed, bar)
    finally:
        for ref in pending:  # interrupted: each run stops at its last checkpoint
            ray.cancel(ref)
        bar.close()
    if lost:
        raise StudyError(
            f"{len(lost)} run(s) lost their Ray worker {max_retries + 1} time(s) "
            f"(first {lost[0]}); the finished runs are kept: run the same command to resume"
        )
    return len(failed)


__all__ = [
    "Job",
    "StudyError",
    "StudyState",
    "check_run_folders",
    "plan",
    "run_data",
    "train_job",
    "run_jobs",
    "run_jobs_ray",
    "validate",
]
