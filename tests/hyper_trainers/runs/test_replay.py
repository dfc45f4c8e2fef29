"""``hyper-train replay``: the logged fitness again, for the best and any generation; videos."""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pytest
from hyper_testing import requires_vivae
from PIL import Image

from hyper_trainers.cli import main

CARTPOLE = "--env CartPole-v1 --algo cmaes --pop-size 6 --episodes 2 --seed 4 --generations 4"
VIVAE = [
    *"--algo hypergp --pop-size 4 --set algorithm.offspring=4 --seed 2 --generations 2".split(),
    "--set",
    "env.kwargs={max_episode_steps: 120}",
]


def train(args: str | list[str], out: Path) -> Path:
    args = args.split() if isinstance(args, str) else args
    assert main([*args, "--out", str(out)]) == 0
    return out


@pytest.fixture(scope="module")
def cartpole_run(tmp_path_factory) -> Path:
    return train(CARTPOLE, tmp_path_factory.mktemp("replay") / "run")


def replayed(capsys, *argv: str) -> tuple[float, float]:
    capsys.readouterr()
    assert main(["replay", *argv]) == 0
    out = capsys.readouterr().out
    match = re.search(r"fitness (\S+) over .*; logged (\S+)", out)
    assert match, out
    return float(match[1]), float(match[2])


def test_replay_prints_the_logged_fitness(cartpole_run, capsys):
    fitness, logged = replayed(capsys, str(cartpole_run))
    assert fitness == logged == json.loads((cartpole_run / "best.json").read_text())["fitness"]


def test_replay_a_generation(cartpole_run, capsys):
    for g in range(4):
        fitness, logged = replayed(capsys, str(cartpole_run), "--generation", str(g))
        saved = json.loads((cartpole_run / "generations" / f"{g:06d}.json").read_text())
        assert fitness == logged == saved["fitness"]


def test_replay_fresh_episodes_and_gif(cartpole_run, capsys, tmp_path):
    gif = tmp_path / "episode.gif"
    replayed(capsys, str(cartpole_run), "--seed", "100", "--video", str(gif), "--frame-skip", "8")
    with Image.open(gif) as image:
        assert image.n_frames > 5 and image.size[0] > 100


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (["--video", "x.avi"], "unknown format '.avi'"),
        (["--episodes", "0"], "argument --episodes: must be at least 1, got 0"),
        (["--generation", "99"], "--generation 99: "),
        (["--generation", "99"], "has generations 0–3"),  # not "is this a run folder?"
    ],
)
def test_replay_bad_input_is_one_line(cartpole_run, capsys, extra, message):
    capsys.readouterr()
    assert main(["replay", str(cartpole_run), *extra]) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1


def test_mp4_needs_an_encoder(cartpole_run, capsys, tmp_path):
    pytest.importorskip("imageio")
    try:
        import imageio_ffmpeg  # noqa: F401
    except ImportError:
        argv = ["replay", str(cartpole_run), "--video", str(tmp_path / "a.mp4")]
        argv += ["--frame-skip", "50"]
        assert main(argv) == 2
        assert "MP4 needs an ffmpeg encoder" in capsys.readouterr().err
    else:
        argv = ["replay", str(cartpole_run), "--video", str(tmp_path / "a.mp4")]
        assert main(argv) == 0 and (tmp_path / "a.mp4").stat().st_size > 0


def test_replay_of_no_run(tmp_path, capsys):
    assert main(["replay", str(tmp_path)]) == 2
    assert "config.json' does not exist" in capsys.readouterr().err


def test_direct_neat_with_hidden_nodes_replays(tmp_path, capsys):
    # NEAT's network has its hidden neurons after the substrate's outputs: best.json's network
    # is larger than the run's substrate, and replay once refused it
    run = train(
        "--env CartPole-v1 --algo neat --pop-size 12 --episodes 2 --seed 1 --generations 6 "
        "--set algorithm.add_node_probability=0.8",
        tmp_path / "run",
    )
    best = json.loads((run / "best.json").read_text())
    outputs = 2  # CartPole's two actions
    assert len(best["network"]["w_in"]) > outputs  # the best genome has hidden nodes
    fitness, logged = replayed(capsys, str(run))
    assert fitness == logged == best["fitness"]


@requires_vivae
def test_vivae_replay_equals_the_log(tmp_path, capsys):
    run = train(VIVAE[:-2], tmp_path / "run")  # the default (1000-step) episode
    fitness, logged = replayed(capsys, str(run))
    assert fitness == logged == json.loads((run / "best.json").read_text())["fitness"]


@requires_vivae
def test_vivae_replay_records_the_track(tmp_path, capsys):
    run = train(VIVAE, tmp_path / "run")  # 120-step episodes: a quick video
    gif = tmp_path / "vivae.gif"
    fitness, logged = replayed(capsys, str(run), "--video", str(gif))
    assert fitness == logged  # the run's number, not the rendered episode's last digits
    with Image.open(gif) as image:
        assert image.n_frames > 30
    # a window (SDL's dummy video driver under pytest): the same episode, the same fitness
    human, _ = replayed(capsys, str(run), "--render", "human")
    assert human == fitness


def test_a_rendered_episode_reports_the_runs_fitness_not_its_own_last_digits(
    cartpole_run, capsys, monkeypatch, tmp_path
):
    import hyper_trainers.cli.replay as cli_replay

    played = cli_replay.play

    def off_in_the_last_digits(*args, **kwargs):
        fitness, length, frames = played(*args, **kwargs)
        return fitness * (1 + 1e-12), length, frames  # within the note's tolerance

    monkeypatch.setattr(cli_replay, "play", off_in_the_last_digits)
    fitness, logged = replayed(capsys, str(cartpole_run), "--video", str(tmp_path / "c.gif"))
    assert fitness == logged


def refused(capsys, argv: list[str], message: str) -> None:
    """The CLI exits 2 with one line on stderr that holds ``message``."""
    capsys.readouterr()
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1 and "Traceback" not in err, err


def no_rollout(monkeypatch) -> None:
    """Any episode played from now on fails the test: the input must be refused before."""
    import hyper_trainers.cli.replay as cli_replay
    import hyper_trainers.evolution.replay as evolution_replay

    def played(*args, **kwargs):
        raise AssertionError("an episode was played before the input was checked")

    monkeypatch.setattr(evolution_replay, "Rollout", played)
    monkeypatch.setattr(cli_replay, "play", played)


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (["--seed", "-1"], "argument --seed: must be at least 0, got -1"),
        (["--episodes", "1000000000"], "argument --episodes: 1000000000 is above the limit of"),
        (["--frame-skip", "10000000"], "argument --frame-skip: 10000000 is above the limit of"),
        (["--frame-skip", "-1"], "argument --frame-skip: must be at least 0"),
        (["--fps", "inf"], "argument --fps: expected a finite number, got inf"),
        (["--fps", "nan"], "argument --fps: expected a finite number, got nan"),
        (["--fps", "0"], "argument --fps: must be in (0, 1000]"),
        (["--generation", "-1"], "argument --generation: must be at least 0"),
        (["--seed", "2147483647", "--episodes", "2"], "the last episode seed would be above"),
        (["--video", "/missing/folder/x.gif"], "folder '/missing/folder' does not exist"),
        (["--render", "human", "--video", "x.gif"], "choose --render human or --video"),
    ],
)
def test_replay_refuses_before_playing(cartpole_run, capsys, monkeypatch, extra, message):
    no_rollout(monkeypatch)
    refused(capsys, ["replay", str(cartpole_run), *extra], message)


def test_replay_video_into_a_read_only_folder(cartpole_run, capsys, monkeypatch, tmp_path):
    import os

    if os.geteuid() == 0:
        pytest.skip("root writes anywhere")
    locked = tmp_path / "locked"
    locked.mkdir(mode=0o500)
    no_rollout(monkeypatch)
    refused(capsys, ["replay", str(cartpole_run), "--video", str(locked / "x.gif")], "permission")


def copied(run: Path, tmp_path: Path) -> Path:
    import shutil

    return Path(shutil.copytree(run, tmp_path / "copy"))


def edit_json(path: Path, change) -> None:
    data = json.loads(path.read_text())
    change(data)
    path.write_text(json.dumps(data))


@pytest.mark.parametrize(
    ("change", "message"),
    [
        (lambda b: b.pop("network"), "best.json': no field 'network'"),
        (lambda b: b.update(network=[1, 2]), "field 'network' must be an object"),
        (lambda b: b["network"].pop("w_rec"), "no field 'network.w_rec'"),
        (lambda b: b["network"].update(w_in=[[1.0]]), "field 'network.w_in' must be a finite"),
        (lambda b: b["network"].update(bias="x"), "field 'network.bias' must be a finite"),
        (lambda b: b.update(generation="2"), "field 'generation' must be a non-negative integer"),
        (lambda b: b.update(index=-3), "field 'index' must be a non-negative integer"),
        (lambda b: b.update(fitness=[1]), "field 'fitness' must be a number or null"),
    ],
)
def test_replay_checks_best_json(cartpole_run, capsys, monkeypatch, tmp_path, change, message):
    run = copied(cartpole_run, tmp_path)
    edit_json(run / "best.json", change)
    no_rollout(monkeypatch)
    refused(capsys, ["replay", str(run)], message)


def test_replay_checks_a_generation_and_the_config(cartpole_run, capsys, tmp_path):
    run = copied(cartpole_run, tmp_path)
    edit_json(run / "generations" / "000001.json", lambda g: g.update(genotype=[1.0, 2.0]))
    refused(
        capsys,
        ["replay", str(run), "--generation", "1"],
        "000001.json': field 'genotype' is not a genotype of this run",
    )
    edit_json(run / "config.json", lambda c: c["config"].update(env=["CartPole-v1"]))
    refused(capsys, ["replay", str(run)], "config.json': field 'config.env' must be an object")
    edit_json(run / "config.json", lambda c: c["config"].update(env={"id": "CartPole-v1"}))
    edit_json(run / "config.json", lambda c: c["config"]["env"].update(episodes=0))
    refused(capsys, ["replay", str(run)], "config.json': env.episodes must be at least 1")


def test_a_run_in_progress_or_not_a_run(cartpole_run, capsys, tmp_path):
    run = copied(cartpole_run, tmp_path)
    (run / "best.json").unlink()  # killed before its first generation ended
    refused(capsys, ["replay", str(run)], "best.json' does not exist")
    refused(capsys, ["replay", str(tmp_path / "nowhere")], "config.json' does not exist")
    (tmp_path / "other").mkdir()
    (tmp_path / "other" / "config.json").write_text('{"a": 1}')
    refused(capsys, ["replay", str(tmp_path / "other")], "is not a hyper-train run's config")


def test_training_refuses_render_mode(tmp_path, capsys):
    out = tmp_path / "run"
    argv = [*CARTPOLE.split(), "--set", "env.kwargs={render_mode: human}", "--out", str(out)]
    refused(capsys, argv, "env.kwargs.render_mode: training envs are not rendered")
    assert not out.exists()


def test_an_old_run_with_render_mode_replays(cartpole_run, capsys, tmp_path):
    run = copied(cartpole_run, tmp_path)
    edit_json(
        run / "config.json", lambda c: c["config"]["env"]["kwargs"].update(render_mode="rgb_array")
    )
    gif = tmp_path / "old.gif"
    fitness, logged = replayed(capsys, str(run), "--video", str(gif), "--frame-skip", "20")
    assert fitness == logged and gif.stat().st_size > 0


def test_frames_are_thinned_as_they_come_and_bounded():
    from hyper_trainers.runs.saved import ReplayError
    from hyper_trainers.runs.video import VIDEO_FRAMES, FrameRecorder

    frame = np.zeros((2, 2, 3), np.uint8)
    recorder = FrameRecorder(0)
    for _ in range(1001):  # a ViVAE episode: 1000 steps and the first frame
        recorder.add(frame)
        assert len(recorder.kept) <= 2 * VIDEO_FRAMES + 1
    kept, stride = recorder.frames()
    assert stride == 4 and len(kept) == 251  # every 4th, as -(-1001 // 300) = 4 gave before
    recorder = FrameRecorder(7)
    for _ in range(30):
        recorder.add(frame)
    kept, stride = recorder.frames()
    assert stride == 7 and len(kept) == 6  # 0, 7, 14, 21, 28 and the last (29)
    small = FrameRecorder(1)
    small._budget = (10 * frame.nbytes, "a test budget")
    with pytest.raises(ReplayError, match="--frame-skip 1: a video of .* would need"):
        for _ in range(100):
            small.add(frame)
