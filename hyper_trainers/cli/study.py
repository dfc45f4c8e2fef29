"""``hyper-train study CONFIG``: every run of a study, in parallel and resumable, then its report.

The runs are run configs (:mod:`hyper_trainers.study.runner`), checked up front and run by
:mod:`hyper_trainers.training` in worker processes (or Ray tasks, with ``--ray``).
"""

from __future__ import annotations

import argparse
import contextlib
import multiprocessing
import os
import signal
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass, replace
from pathlib import Path

from hyper_trainers.cli.parser import Parser, UsageError, fail
from hyper_trainers.core.evaluators.base import available_cores
from hyper_trainers.core.interrupts import interrupted_by, interrupted_status, sigterm_interrupts
from hyper_trainers.core.ray_session import RaySessionError, check_shared_folder, start_ray
from hyper_trainers.core.typed_config import ConfigError
from hyper_trainers.runs.claim import FolderError, claim_folder
from hyper_trainers.runs.plots import PlotError
from hyper_trainers.study.config import MAX_WORKERS, StudySpec, bundled_studies, load_study
from hyper_trainers.study.pilot import pilot_study, write_pilot
from hyper_trainers.study.report import write_report
from hyper_trainers.study.runner import (
    Job,
    StudyError,
    StudyState,
    check_run_folders,
    plan,
    run_jobs,
    run_jobs_ray,
    validate,
)
from hyper_trainers.study.transfer import run_transfer

PROG = "hyper-train study"


def build_parser() -> argparse.ArgumentParser:
    names = ", ".join(sorted(bundled_studies()))
    parser = Parser(
        prog=PROG,
        description="Run a study (settings × seeds, in parallel, resumable), the transfer "
        "experiment, and write its tables and figures. See docs/results.md.",
    )
    parser.add_argument(
        "config", metavar="CONFIG", help=f"a study YAML/JSON file or a bundled study ({names})"
    )
    parser.add_argument(
        "--quick",
        action="store_true",
        help="the small variant: each setting's quick budget and at most the study's quick seeds "
        "(paper: 2, road: 3)",
    )
    parser.add_argument(
        "--out", metavar="DIR", help="study folder (default runs/study-<name>[-quick])"
    )
    parser.add_argument(
        "--report", metavar="DIR", help="where tables and figures go (default DIR/report)"
    )
    parser.add_argument(
        "--workers",
        type=int,
        metavar="N",
        help="runs at once, and the report's replays of them (default: every core)",
    )
    parser.add_argument(
        "--report-only", action="store_true", help="only rewrite the report from finished runs"
    )
    parser.add_argument(
        "--partial",
        action="store_true",
        help="with --report-only: report the settings whose runs have all finished, leaving out "
        "the others (a look at a study still running)",
    )
    parser.add_argument(
        "--ray",
        action="store_true",
        help="run the runs as Ray tasks: a local Ray with --workers CPUs, or --ray-address",
    )
    parser.add_argument(
        "--ray-address",
        metavar="ADDR",
        help="join this Ray cluster ('auto', 'host:6379', 'ray://host:10001'); needs --ray "
        "and an --out folder every node sees. See docs/ray.md.",
    )
    parser.add_argument(
        "--pilot",
        action="store_true",
        help="run the study file's pilot (random search from each initializer, in DIR/pilot) "
        "and print the levels it reaches in under 10 %% of its runs, for the study file",
    )
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    return parser


def _join_ray(
    args: argparse.Namespace, workers: int, out: Path, stack: contextlib.ExitStack
) -> tuple[int | None, int]:
    """Start or join Ray (shut down when ``stack`` closes, if started here) and check that every
    node shares ``out``; returns the runs at once (None: as the cluster schedules) and nodes."""
    local = args.ray_address is None
    if start_ray(args.ray_address, workers if local else None, f"{PROG} --ray"):
        stack.callback(_shutdown_ray)
    nodes = check_shared_folder(out)  # refused: the claim's release removes a new, empty out
    return (workers if local or args.workers else None), nodes


def _ray_cpus() -> float:
    import ray

    return ray.cluster_resources().get("CPU", 1)


def _shutdown_ray() -> None:
    import ray

    ray.shutdown()


def main(argv: Sequence[str]) -> int:
    """``hyper-train study``: 0 done, 1 a run failed, 2 bad input or a folder in use, 130
    interrupted (Ctrl-C), 143 terminated (SIGTERM, passed on to the worker processes)."""
    with contextlib.ExitStack() as stack:
        try:
            stack.enter_context(sigterm_interrupts(forward=_terminate_workers))
            return _study(argv, stack)
        except KeyboardInterrupt as interrupt:
            print(
                f"{PROG}: {interrupted_by(interrupt)}; finished runs are kept: run the same "
                "command to resume",
                file=sys.stderr,
            )
            return interrupted_status(interrupt)


def _terminate_workers() -> None:
    """SIGTERM to this process's worker processes: each run stops at a clean point, as on
    Ctrl-C (which the terminal sends to every process of the group)."""
    for child in multiprocessing.active_children():
        with contextlib.suppress(OSError):
            if child.pid is not None:
                os.kill(child.pid, signal.SIGTERM)


@dataclass(frozen=True)
class _Setup:
    """What the command line resolved to, checked, before any run starts."""

    args: argparse.Namespace
    study: StudySpec
    out: Path
    report: Path
    state: StudyState
    jobs: list[Job]
    cores: int
    workers: int  # --workers, the study's or every core: runs at once, and the replays
    main_study: StudySpec | None = None  # the study file's, when ``study`` is its pilot
    ray_limit: int | None = None  # on Ray: runs at once (None: as the cluster schedules)
    nodes: int = 0  # the Ray nodes; 0 when the runs are not Ray tasks


def _study(argv: Sequence[str], stack: contextlib.ExitStack) -> int:
    try:
        setup = _set_up(argv, stack)
    except (UsageError, ConfigError, StudyError, RaySessionError, FolderError) as error:
        return fail(str(error), 2)
    if not setup.args.report_only:
        status = _run(setup)
        if status:
            return status
    if setup.args.pilot:
        return _pilot(setup)
    study, state, jobs = setup.study, setup.state, setup.jobs
    missing = [j for j in jobs if not state.done(j)]
    if missing and not setup.args.partial:
        return fail(
            f"{len(missing)} run(s) not finished (e.g. {missing[0].key}); run the study, or report "
            "the finished settings with --partial",
            2,
        )
    if missing:
        partial = _finished_part(study, missing)
        if partial is None:
            return fail(f"no setting has finished all its runs ({len(missing)} to go)", 2)
        study = partial
    return _report(setup, study)


def _set_up(argv: Sequence[str], stack: contextlib.ExitStack) -> _Setup:
    """Parse and check the command line, read the study, claim its folder (not for a partial
    report) and, when runs are to be Ray tasks, join Ray (all shut down when ``stack`` closes)."""
    args = build_parser().parse_args(list(argv))
    _check_flags(args)
    study = load_study(args.config)
    main_study = study
    if args.quick:
        study = study.quickened()
    out = Path(args.out) if args.out else Path("runs") / f"study-{study.name}"
    if args.pilot:  # a study of its own, in the main study's folder
        study, out = pilot_study(main_study, args.quick), out / "pilot"
    if args.ray:  # every node finds the run folders at the same, absolute, path
        out = out.resolve()
    if not args.partial:  # a partial report only reads finished runs, beside a running study
        stack.enter_context(claim_folder(out, "study folder"))  # one study at a time in out
    default = "report-partial" if args.partial else "report"
    report = Path(args.report) if args.report else out / default
    cores = available_cores()
    workers = args.workers or study.workers or cores
    state = StudyState(out, study, args.quick)
    if state.changes:
        print(
            f"{PROG}: the study file changed since {out} was written: " + "; ".join(state.changes),
            file=sys.stderr,
        )
    jobs = plan(study, out)
    if not args.report_only:
        validate(study, out)
    gone = check_run_folders(jobs, state)  # what it counts or continues is the run it defines
    if gone:
        print(
            f"{PROG}: {len(gone)} finished run(s) no longer have a folder (e.g. {gone[0]}); "
            "they count as not finished, and run again",
            file=sys.stderr,
        )
    setup = _Setup(args, study, out, report, state, jobs, cores, workers, main_study)
    if args.ray and not args.report_only and not all(state.done(j) for j in jobs):
        ray_limit, nodes = _join_ray(args, workers, out, stack)
        return replace(setup, ray_limit=ray_limit, nodes=nodes)
    return setup


def _run(setup: _Setup) -> int:
    """Run the runs not finished yet, in a session of study.json: 0 when every one finished,
    1 (and the line saying so) when one failed."""
    args, state, jobs = setup.args, setup.state, setup.jobs
    todo = [j for j in jobs if not state.done(j)]
    workers, at_once = setup.workers, f"{setup.workers} at once"
    if setup.nodes:
        workers = setup.ray_limit or int(_ray_cpus())
        at_once = f"Ray tasks on {setup.nodes} node(s), {workers} at once"
    print(
        f"{PROG}: {setup.study.name}: {len(jobs)} runs ({len(jobs) - len(todo)} finished before), "
        f"{at_once}, folder {setup.out}",
        file=sys.stderr,
    )
    if todo:
        state.begin_session(
            {
                "started": time.strftime("%Y-%m-%dT%H:%M:%S"),
                "workers": workers,
                **({"ray": args.ray_address or "local"} if args.ray else {}),
                "cores": setup.cores,
                "runs": len(todo),
            }
        )
    try:
        if setup.nodes:
            failed = run_jobs_ray(
                jobs, state, workers=setup.ray_limit, progress=not args.no_progress
            )
        else:
            failed = run_jobs(jobs, state, workers, progress=not args.no_progress)
    except StudyError as error:
        return fail(str(error), 1)
    finally:
        if todo:
            state.end_session()
    if failed:
        return fail(f"{failed} run(s) failed; see {setup.out / 'logs'}; rerun to retry them", 1)
    return 0


def _report(setup: _Setup, study: StudySpec) -> int:
    """The transfer experiment and the report of ``study`` (the whole study, or the finished
    part of it), their replays on at most this machine's cores whatever Ray has."""
    measuring = min(setup.workers, setup.cores)
    out, report = setup.out, setup.report
    start = time.perf_counter()
    transfers = run_transfer(study, out, measuring) if study.transfer is not None else None
    try:
        written = write_report(study, out, report, setup.state.data, transfers, measuring)
    except PlotError as error:  # a run folder damaged since it finished
        return fail(str(error), 2)
    print(
        f"{PROG}: report {report} ({len(written)} files, {time.perf_counter() - start:.0f} s)",
        file=sys.stderr,
    )
    print(f"results {report / 'results.md'}")
    return 0


def _pilot(setup: _Setup) -> int:
    """The pilot's pilot.csv, and the levels to write into the study file, printed."""
    assert setup.main_study is not None
    try:
        path, lines = write_pilot(setup.main_study, setup.study, setup.out)
    except PlotError as error:
        return fail(str(error), 2)
    print(f"{PROG}: pilot {path}", file=sys.stderr)
    print("\n".join(lines))
    return 0


def _finished_part(study: StudySpec, missing: Sequence[Job]) -> StudySpec | None:
    """A partial report's study: the settings with no run in ``missing`` (None if none is
    left), its page saying what it leaves out."""
    unfinished = {j.setting for j in missing}
    kept = {s.name for s in study.settings} - unfinished
    if not kept:
        return None
    print(
        f"{PROG}: a partial report: {len(kept)} of {len(study.settings)} settings "
        f"({len(missing)} run(s) to go in {', '.join(sorted(unfinished))})",
        file=sys.stderr,
    )
    left_out = ", ".join(s.label for s in study.settings if s.name in unfinished)
    return replace(
        study.part(kept),
        description=f"**A partial report**: {len(missing)} run(s) had not finished, so it "
        f"leaves out {left_out}.\n\n{study.description}",
    )


def _check_flags(args: argparse.Namespace) -> None:
    """The flags that go together, before anything is read."""
    if args.ray_address is not None and not args.ray:
        raise UsageError("--ray-address needs --ray")
    if args.partial and not args.report_only:
        raise UsageError("--partial needs --report-only")
    if args.workers is not None and args.workers < 1:
        raise UsageError(f"--workers must be at least 1, got {args.workers}")
    if args.workers is not None and args.workers > MAX_WORKERS:
        raise UsageError(
            f"--workers {args.workers} is above the limit of {MAX_WORKERS} runs at once "
            "(a process each); for more, use --ray on a cluster"
        )
    if args.pilot and (args.report_only or args.partial):
        raise UsageError("--pilot runs the pilot; it goes with neither --report-only nor --partial")
    if args.report_only and args.ray:  # its replays run here, on --workers processes
        raise UsageError("--ray is unused by --report-only, which trains nothing")
