"""``hyper-train study CONFIG``: every run of a study, in parallel and resumable, then its report.

Each run is an ordinary ``hyper-train`` run (the same command line a user would type, so
``replay``, ``plot`` and ``show`` work on it) in ``OUT/runs/<setting>/seed-<k>``, its output in
``OUT/logs``. Runs go to a process pool, one run per core and the longest first: for many small
runs that uses the cores better than splitting each generation (no per-generation IPC, and each
run stays bit-for-bit what a serial run gives). Every worker runs with one BLAS and one torch
thread.

``OUT/study.json`` records the study and which runs finished. Running the same command again
after an interruption (Ctrl-C, a killed worker, a reboot) skips finished runs, continues evolution
runs from their checkpoints (exactly: a resumed run equals an uninterrupted one) and restarts
unfinished PPO runs, which cannot resume. Then come the transfer experiment
(:mod:`hyper_trainers.transfer`) and the report (:mod:`hyper_trainers.study_report`).
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import shutil
import sys
import time
import traceback
from collections.abc import Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass
from multiprocessing import get_context
from pathlib import Path
from typing import Any

from tqdm import tqdm

from hyper_trainers import __version__
from hyper_trainers.run_folder import atomic_write_json
from hyper_trainers.study_config import (
    SettingSpec,
    StudySpec,
    bundled_studies,
    load_study,
    run_folder,
    run_key,
)
from hyper_trainers.typed_config import ConfigError

PROG = "hyper-train study"
#: rough seconds per unit of budget, only to start the longest runs first
_SECONDS_PER_GENERATION = 0.3
_SECONDS_PER_PPO_STEP = 1 / 4000
_SECONDS_PER_EVOLUTION_STEP = 1 / 350_000
_THREAD_VARIABLES = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")
#: how often a study rebuilds its pool after a worker process died
MAX_POOL_RESTARTS = 3


class StudyError(Exception):
    """Bad study input or output folder; reported in one line with exit status 2."""


@dataclass(frozen=True)
class Job:
    """One run of a study: its command line, folder and log."""

    setting: str
    seed: int
    argv: tuple[str, ...]
    folder: str
    log: str
    ppo: bool
    cost: float

    @property
    def key(self) -> str:
        return run_key(self.setting, self.seed)


def run_argv(study: StudySpec, setting: SettingSpec, seed: int, folder: Path) -> list[str]:
    """The ``hyper-train`` command line of one run (without the program name)."""
    options = {k: v for k, v in setting.algorithm.items() if k != "name"}
    argv = ["--env", study.env, "--algo", setting.algo, "--seed", str(seed), "--out", str(folder)]
    if setting.is_ppo:
        argv += ["--timesteps", str(setting.env_steps)]
    elif setting.generations is not None:
        argv += ["--generations", str(setting.generations)]
    else:
        argv += ["--set", "generations=null", "--set", f"max_env_steps={setting.env_steps}"]
    overrides = {
        **{f"algorithm.{k}": v for k, v in options.items()},
        **{f"env.kwargs.{k}": v for k, v in setting.env_kwargs.items()},
        **setting.set,
    }
    for key, value in overrides.items():
        argv += ["--set", f"{key}={_yaml_value(value)}"]
    return argv


def _yaml_value(value: Any) -> str:
    return json.dumps(value)  # JSON is YAML: --set parses it back to the same value


def _cost(setting: SettingSpec) -> float:
    grid = setting.env_kwargs.get("sensor_grid")
    scale = 1.0 if grid is None else max(1.0, (grid[0] * grid[1] / 15) ** 0.5)
    if setting.is_ppo:
        return float(setting.env_steps or 0) * _SECONDS_PER_PPO_STEP
    if setting.generations is not None:
        return setting.generations * _SECONDS_PER_GENERATION * scale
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
                    tuple(run_argv(study, setting, seed, folder)),
                    str(folder),
                    str(out / "logs" / f"{setting.name}-seed-{seed}.log"),
                    setting.is_ppo,
                    _cost(setting),
                )
            )
    return sorted(jobs, key=lambda j: -j.cost)


def validate(study: StudySpec, out: Path) -> None:
    """Resolve every setting as the CLI would (seed 0), so a bad key fails before any run."""
    from hyper_trainers import cli, ppo
    from hyper_trainers.envs import EnvError
    from hyper_trainers.experiment import prepare

    transfer = study.transfer
    for setting in study.settings:
        argv = run_argv(study, setting, 0, run_folder(out, setting.name, 0))
        grids = transfer.grids if transfer and setting.name in transfer.settings else ()
        try:
            args = cli.build_parser().parse_args(argv)
            if setting.is_ppo:
                ppo._resolve(args)
                ppo._require_sb3()  # fail now, not after the evolution runs
            else:
                prepare(cli.resolve_config(args))
            for grid in grids:  # the transfer experiment needs the env to take each grid
                grid_argv = [*argv, "--set", f"env.kwargs.sensor_grid={list(grid)}"]
                prepare(cli.resolve_config(cli.build_parser().parse_args(grid_argv)))
        except (cli.UsageError, ConfigError, EnvError, ValueError) as error:
            where = f" at sensor grid {list(grid)}" if grids else ""
            raise StudyError(f"setting '{setting.name}'{where}: {error}") from None


def _run_job(job: Job) -> tuple[str, int, float]:
    """Run one job in this (worker) process, its output going to the job's log."""
    from hyper_trainers import cli

    folder = Path(job.folder)
    argv = list(job.argv)
    if folder.exists():
        if job.ppo or not (folder / "config.json").exists():
            shutil.rmtree(folder)  # PPO cannot resume, and a folder without config holds nothing
        else:
            argv = ["--resume", str(folder)]
    Path(job.log).parent.mkdir(parents=True, exist_ok=True)
    start = time.perf_counter()
    with open(job.log, "a", encoding="utf-8") as log:
        print(f"# {time.strftime('%Y-%m-%d %H:%M:%S')} hyper-train {' '.join(argv)}", file=log)
        log.flush()
        with contextlib.redirect_stdout(log), contextlib.redirect_stderr(log):
            try:
                status = cli.main(argv)
            except KeyboardInterrupt:
                status = 130
            except BaseException:  # an unexpected failure: keep the traceback in the log
                traceback.print_exc()
                status = 1
    return job.key, status, time.perf_counter() - start


class StudyState:
    """``OUT/study.json``: the study, the versions, and every finished run (main process only)."""

    def __init__(self, out: Path, study: StudySpec, quick: bool) -> None:
        self.path = out / "study.json"
        self.data: dict[str, Any] = {
            "package": "vivae-hyper",
            "version": __version__,
            "study": study.to_dict(),
            "identity": study.identity(),
            "quick": quick,
            "runs": {},
            "sessions": [],
        }
        if self.path.exists():
            try:
                saved = json.loads(self.path.read_text(encoding="utf-8"))
            except (OSError, ValueError) as error:
                raise StudyError(f"cannot read '{self.path}': {error}") from None
            if saved.get("identity") != study.identity():
                raise StudyError(
                    f"'{out}' holds another study (or the same one with other settings); "
                    "choose --out"
                )
            self.data["runs"] = saved.get("runs", {})
            self.data["sessions"] = saved.get("sessions", [])

    def done(self, job: Job) -> bool:
        return self.data["runs"].get(job.key, {}).get("status") == "done"

    def record(self, key: str, status: int, seconds: float) -> None:
        entry = self.data["runs"].get(key, {"wall_time_s": 0.0})
        entry["wall_time_s"] = float(entry.get("wall_time_s", 0.0)) + seconds
        entry["status"] = "done" if status == 0 else ("interrupted" if status == 130 else "failed")
        entry["exit_status"] = status
        self.data["runs"][key] = entry
        self.save()

    def add_session(self, session: dict[str, Any]) -> None:
        self.data["sessions"].append(session)
        self.save()

    def save(self) -> None:
        self.path.parent.mkdir(parents=True, exist_ok=True)
        atomic_write_json(self.path, self.data)


def run_jobs(jobs: Sequence[Job], state: StudyState, workers: int, progress: bool = True) -> int:
    """Run the unfinished jobs on ``workers`` processes; returns how many failed.

    A worker process that dies (killed, out of memory) breaks the pool: the pool is rebuilt, up
    to ``MAX_POOL_RESTARTS`` times, and the runs it was running continue from their checkpoints.
    """
    todo = [j for j in jobs if not state.done(j)]
    failed: set[str] = set()
    if not todo:
        return 0
    for variable in _THREAD_VARIABLES:  # spawned workers inherit these before numpy loads
        os.environ.setdefault(variable, "1")
    bar = tqdm(
        total=len(jobs),
        initial=len(jobs) - len(todo),
        desc="study",
        unit="run",
        file=sys.stderr,
        disable=not progress,
        dynamic_ncols=True,
    )
    restarts = 0
    try:
        while True:
            remaining = [j for j in todo if not state.done(j) and j.key not in failed]
            if not remaining or not _run_pool(remaining, state, workers, failed, bar):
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
    jobs: Sequence[Job], state: StudyState, workers: int, failed: set[str], bar: Any
) -> bool:
    """Run ``jobs`` on one pool; True if the pool broke (a worker died) before the end."""
    pool = ProcessPoolExecutor(max_workers=min(workers, len(jobs)), mp_context=get_context("spawn"))
    try:
        pending: dict[Future[tuple[str, int, float]], Job] = {
            pool.submit(_run_job, j): j for j in jobs
        }
        while pending:
            finished, _ = wait(pending, return_when=FIRST_COMPLETED)
            for future in finished:
                job = pending.pop(future)
                try:
                    key, status, seconds = future.result()
                except BrokenProcessPool:
                    return True
                state.record(key, status, seconds)
                if status != 0:
                    failed.add(key)
                    bar.write(
                        f"{PROG}: {key} failed (exit {status}); see {job.log}", file=sys.stderr
                    )
                bar.set_postfix_str(f"{key} {seconds:.0f} s", refresh=False)
                bar.update(1)
        return False
    finally:
        pool.shutdown(wait=True, cancel_futures=True)


def build_parser() -> argparse.ArgumentParser:
    from hyper_trainers.cli import _Parser

    names = ", ".join(sorted(bundled_studies()))
    parser = _Parser(
        prog=PROG,
        description="Run a study (settings × seeds, in parallel, resumable), the transfer "
        "experiment, and write its tables and figures. See docs/results.md.",
    )
    parser.add_argument(
        "config", metavar="CONFIG", help=f"a study YAML/JSON file or a bundled study ({names})"
    )
    parser.add_argument(
        "--quick", action="store_true", help="the small variant: 3 seeds, short budgets"
    )
    parser.add_argument(
        "--out", metavar="DIR", help="study folder (default runs/study-<name>[-quick])"
    )
    parser.add_argument(
        "--report", metavar="DIR", help="where tables and figures go (default DIR/report)"
    )
    parser.add_argument(
        "--workers", type=int, metavar="N", help="runs at once (default: every core)"
    )
    parser.add_argument(
        "--report-only", action="store_true", help="only rewrite the report from finished runs"
    )
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    return parser


def _cores() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover (not Linux)
        return os.cpu_count() or 1


def main(argv: Sequence[str]) -> int:
    """``hyper-train study``: 0 done, 1 a run failed, 2 bad input, 130 interrupted."""
    from hyper_trainers.cli import UsageError, _fail

    try:
        args = build_parser().parse_args(list(argv))
        study = load_study(args.config)
        if args.quick:
            study = study.quickened()
        out = Path(args.out) if args.out else Path("runs") / f"study-{study.name}"
        report = Path(args.report) if args.report else out / "report"
        if args.workers is not None and args.workers < 1:
            raise UsageError(f"--workers must be at least 1, got {args.workers}")
        workers = args.workers or study.workers or _cores()
        state = StudyState(out, study, args.quick)
        jobs = plan(study, out)
        if not args.report_only:
            validate(study, out)
    except (UsageError, ConfigError, StudyError) as error:
        return _fail(str(error), 2)

    if not args.report_only:
        todo = [j for j in jobs if not state.done(j)]
        print(
            f"{PROG}: {study.name}: {len(jobs)} runs ({len(jobs) - len(todo)} finished before), "
            f"{workers} at once, folder {out}",
            file=sys.stderr,
        )
        start, started = time.perf_counter(), time.strftime("%Y-%m-%dT%H:%M:%S")
        try:
            failed = run_jobs(jobs, state, workers, progress=not args.no_progress)
        except StudyError as error:
            return _fail(str(error), 1)
        except KeyboardInterrupt:
            print(
                f"{PROG}: interrupted; finished runs are kept: run the same command to resume",
                file=sys.stderr,
            )
            return 130
        finally:
            if todo:
                state.add_session(
                    {
                        "started": started,
                        "workers": workers,
                        "cores": _cores(),
                        "runs": len(todo),
                        "wall_time_s": time.perf_counter() - start,
                    }
                )
        if failed:
            return _fail(f"{failed} run(s) failed; see {out / 'logs'}; rerun to retry them", 1)
    missing = [j.key for j in jobs if not state.done(j)]
    if missing:
        return _fail(f"{len(missing)} run(s) not finished (e.g. {missing[0]}); run the study", 2)

    from hyper_trainers import study_report, transfer

    start = time.perf_counter()
    transfers = transfer.run_transfer(study, out) if study.transfer is not None else None
    written = study_report.write_report(study, out, report, state.data, transfers)
    print(
        f"{PROG}: report {report} ({len(written)} files, {time.perf_counter() - start:.0f} s)",
        file=sys.stderr,
    )
    print(f"results {report / 'results.md'}")
    return 0


__all__ = ["Job", "StudyError", "main", "plan", "run_argv"]
