"""``hyper-train plot``: convergence and population pictures from run folders (headless)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from hyper_trainers.cli import main
from hyper_trainers.runs import plots
from hyper_trainers.runs.plots import median_curve, quantile_curves

CARTPOLE = "--env CartPole-v1 --algo cmaes --pop-size 6 --generations {g} --seed {s} --target 200"


@pytest.fixture(scope="module")
def runs(tmp_path_factory) -> list[Path]:
    root = tmp_path_factory.mktemp("plots")
    folders = []
    for seed, generations in [(1, 5), (2, 7), (3, 6)]:
        out = root / f"s{seed}"
        args = CARTPOLE.format(g=generations, s=seed).split()
        assert main([*args, "--out", str(out)]) == 0
        folders.append(out)
    return folders


def picture(path: Path) -> np.ndarray:
    with Image.open(path) as image:
        pixels = np.asarray(image.convert("RGB"))
    assert pixels.shape[0] > 200 and pixels.shape[1] > 300
    assert len(np.unique(pixels.reshape(-1, 3), axis=0)) > 20  # something was drawn
    return pixels


@pytest.mark.parametrize("x", ["generation", "env_steps"])
def test_convergence_of_several_runs(runs, tmp_path, x, capsys):
    out = tmp_path / f"conv-{x}.png"
    assert main(["plot", *map(str, runs), "--x", x, "--out", str(out)]) == 0
    assert str(out) in capsys.readouterr().out
    picture(out)


def test_another_metric_without_median(runs, tmp_path):
    out = tmp_path / "mean.png"
    argv = ["plot", *map(str, runs), "--metric", "mean_fitness", "--no-median", "--out", str(out)]
    assert main(argv) == 0
    picture(out)
    assert main(["plot", str(runs[0]), "--metric", "nope", "--out", str(out)]) == 2


def test_one_run_defaults_into_its_folder(runs):
    assert main(["plot", str(runs[0])]) == 0
    picture(runs[0] / "convergence.png")
    assert main(["plot", str(runs[0]), "--population"]) == 0
    picture(runs[0] / "population.png")


def test_a_reference_is_one_more_dashed_line_with_its_label(runs, tmp_path, monkeypatch):
    saved = []
    save = plots.atomic_save_figure
    monkeypatch.setattr(
        plots, "atomic_save_figure", lambda fig, out: saved.append(fig) or save(fig, out)
    )
    label = "random search (random, HyperGP's), same evaluations"
    x, y = np.array([0, 1, 2]), np.array([15.0, 25.0, 35.0])
    plots.plot_convergence(runs, tmp_path / "plain.png", target=200)
    out = plots.plot_convergence(runs, tmp_path / "ref.png", target=200, references=[(label, x, y)])
    before, after = (fig.axes[0].get_lines() for fig in saved)
    assert len(after) == len(before) + 1
    (line,) = [line for line in after if line.get_label() == label]
    assert line.get_linestyle() == "--" and line.get_color() == plots.REFERENCE_COLOURS[0]
    assert line.get_xdata().tolist() == [0, 1, 2] and line.get_ydata().tolist() == y.tolist()
    assert label in [t.get_text() for t in saved[1].axes[0].get_legend().get_texts()]
    picture(out)


def test_median_curve_by_generation_and_by_steps():
    xs = [np.array([0, 1, 2]), np.array([0, 1]), np.array([0, 1, 2, 3])]
    ys = [np.array([1.0, 2, 3]), np.array([0.0, 5]), np.array([2.0, 2, 2, 9])]
    gx, gy = median_curve(xs, ys, steps=False)
    assert gx.tolist() == [0, 1, 2] and gy.tolist() == [1.0, 2.0, 2.5]
    sx, sy = median_curve(
        [np.array([10, 30]), np.array([20, 40])],
        [np.array([1.0, 3]), np.array([2.0, 4])],
        steps=True,
    )
    assert sx.tolist() == [10, 20, 30, 40] and sy[1] == 1.5


def test_quantile_curves_read_the_runs_where_half_have_data():
    """Five runs by env steps: at 10 all five are 1..5 (quartiles 2 and 4); at 20 one run has
    ended (three of four runs: 10, 20, 30 and the 4 it keeps); at 30 only two have data."""
    xs = [np.array([10, 20, 30])] * 2 + [np.array([10, 20])] * 2 + [np.array([10])]
    ys = [np.array([1.0, 10, 11]), np.array([2.0, 20, 22]), np.array([3.0, 30])]
    ys += [np.array([4.0, 4]), np.array([5.0])]
    x, (low, mid, high) = quantile_curves(xs, ys, True, (0.25, 0.5, 0.75))
    assert x.tolist() == [10, 20]
    assert (
        low.tolist() == [2.0, 8.5] and mid.tolist() == [3.0, 15.0] and high.tolist() == [4.0, 22.5]
    )
    assert median_curve(xs, ys, steps=True)[1].tolist() == mid.tolist()


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--population", "a", "b"], "--population draws one run"),
        (["--out", "x.txt"], "--out must end in .png"),
        (["--labels", "one", "two"], "--labels: 2 names for 1 folders"),
    ],
)
def test_bad_input_is_one_line(runs, argv, message, capsys):
    folders = [] if "a" in argv else [str(runs[0])]
    assert main(["plot", *folders, *argv]) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1


def test_plot_of_no_run(tmp_path, capsys):
    assert main(["plot", str(tmp_path)]) == 2
    assert "metrics.csv' does not exist" in capsys.readouterr().err


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--target", "nan"], "argument --target: expected a finite number, got nan"),
        (["--target=-inf"], "argument --target: expected a finite number, got -inf"),
        (["--out", "/missing/folder/c.png"], "folder '/missing/folder' does not exist"),
        (["--population", "--out", "/missing/p.png"], "folder '/missing' does not exist"),
        (["--title", "t" * 5000], "argument --title: 5 000 characters, above the limit"),
    ],
)
def test_refused_before_drawing(runs, argv, message, capsys, monkeypatch):
    import hyper_trainers.cli.plot as cli_plot

    def drawn(*args, **kwargs):
        raise AssertionError("drawn before the input was checked")

    monkeypatch.setattr(cli_plot, "plot_convergence", drawn)
    monkeypatch.setattr(cli_plot, "plot_population", drawn)
    assert main(["plot", str(runs[0]), *argv]) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1


def broken_run(runs, tmp_path) -> Path:
    import shutil

    run = Path(shutil.copytree(runs[0], tmp_path / "broken"))
    for picture_file in run.glob("*.png"):  # drawn by the tests above
        picture_file.unlink()
    return run


@pytest.mark.parametrize(
    ("content", "argv", "message"),
    [
        ("", [], "has no rows yet"),
        ("generation,best_so_far,env_steps\n", [], "has no rows yet"),
        ("a,b\n1,2\n", [], "has no 'generation' column"),
        ("generation,best_so_far,env_steps\n0,1,10\n1,x,20\n", [], "line 3: column 'best_so"),
        ("generation,best_so_far,env_steps\n0,1,10\n1,2\n", [], "line 3: column 'env_steps'"),
        ("generation,best_so_far,env_steps\n0,1,nan\n", [], "column 'env_steps' must be finite"),
        ("generation,best_so_far,env_steps,m\n0,1,1,a\n", ["--metric", "m"], "column 'm' must"),
        (b"\xff\xfe\x00", [], "cannot read"),
    ],
)
def test_bad_metrics_csv(runs, tmp_path, capsys, content, argv, message):
    run = broken_run(runs, tmp_path)
    path = run / "metrics.csv"
    path.write_bytes(content if isinstance(content, bytes) else content.encode())
    assert main(["plot", str(run), *argv, "--out", str(tmp_path / "c.png")]) == 2
    err = capsys.readouterr().err
    assert message in err and str(path) in err and err.count("\n") == 1
    assert not (tmp_path / "c.png").exists()


@pytest.mark.parametrize(
    ("arrays", "message"),
    [
        (None, "truncated or corrupt"),
        ({"fitness": np.ones(3)}, "has no 'sizes' array"),
        ({"fitness": np.ones(3), "sizes": np.array([2, 2])}, "sizes do not add up"),
        ({"fitness": np.ones((3, 1)), "sizes": np.array([3])}, "must be a 1-d array"),
    ],
)
def test_bad_population_npz(runs, tmp_path, capsys, arrays, message):
    run = broken_run(runs, tmp_path)
    path = run / "population.npz"
    if arrays is None:
        path.write_bytes(path.read_bytes()[:100])  # cut short, as by a full disk
    else:
        np.savez(path, **arrays)
    assert main(["plot", str(run), "--population"]) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1
    assert not (run / "population.png").exists()


def test_a_run_config_with_a_bad_target(runs, tmp_path, capsys):
    import json

    run = broken_run(runs, tmp_path)
    saved = json.loads((run / "config.json").read_text())
    saved["config"]["target"] = "high"
    (run / "config.json").write_text(json.dumps(saved))
    assert main(["plot", str(run)]) == 2
    assert "config.json': field 'config.target' must be a finite number" in capsys.readouterr().err
    assert main(["plot", str(run), "--target", "100"]) == 0  # a target given is used instead
