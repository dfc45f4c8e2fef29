"""``hyper-train replay``: the logged fitness again, for the best and any generation; videos."""

from __future__ import annotations

import json
import re
from pathlib import Path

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
        (["--generation", "99"], "does not exist"),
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
    assert fitness == pytest.approx(logged, rel=1e-12)
    with Image.open(gif) as image:
        assert image.n_frames > 30
    # a window (SDL's dummy video driver under pytest): the same episode, the same fitness
    human, _ = replayed(capsys, str(run), "--render", "human")
    assert human == fitness
