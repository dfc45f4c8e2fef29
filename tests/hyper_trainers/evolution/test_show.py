"""``hyper-train show``: formulas and network pictures of a run's best controller."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from hyper_testing import requires_vivae
from PIL import Image

from hyper_trainers.cli import main
from hyper_trainers.evolution.show import draw_network, formulas_of
from hyper_trainers.gp import tree as trees
from hyper_trainers.gp.tree import Call, Const, Var


def picture(path: Path) -> np.ndarray:
    with Image.open(path) as image:
        pixels = np.asarray(image.convert("RGB"))
    assert pixels.shape[0] > 100 and pixels.shape[1] > 300
    assert len(np.unique(pixels.reshape(-1, 3), axis=0)) > 20
    return pixels


@requires_vivae
def test_hypergp_formulas_and_network(tmp_path, capsys):
    run = tmp_path / "run"
    args = "--algo hypergp --pop-size 4 --set algorithm.offspring=4 --generations 2 --seed 3"
    assert main([*args.split(), "--out", str(run)]) == 0
    capsys.readouterr()
    assert main(["show", str(run)]) == 0
    out = capsys.readouterr().out
    for group in ("input", "recurrent", "bias"):
        assert f"f_{group} = " in out and f"latex f_{{{group}}} = " in out
    picture(run / "network.png")
    picture(run / "network-formulas.png")
    assert main(["show", str(run), "--generation", "0", "--out", str(tmp_path / "g0.png")]) == 0
    picture(tmp_path / "g0.png")


def test_neat_genome_and_network(tmp_path, capsys):
    from hyper_trainers.algorithms import ALGORITHMS

    if "neat" not in ALGORITHMS:
        pytest.skip("neat is not registered yet")
    run = tmp_path / "run"
    args = "--env CartPole-v1 --algo neat --pop-size 6 --generations 1"
    assert main([*args.split(), "--out", str(run)]) == 0
    assert main(["show", str(run)]) == 0
    picture(run / "network.png")
    picture(run / "network-genome.png")


def test_direct_encoding_network(tmp_path, capsys):
    run = tmp_path / "run"
    args = "--env CartPole-v1 --algo cmaes --pop-size 4 --generations 1"
    assert main([*args.split(), "--out", str(run)]) == 0
    assert main(["show", str(run), "--out", str(tmp_path / "net.png")]) == 0
    assert "direct encoding" in capsys.readouterr().out
    picture(tmp_path / "net.png")


def test_marks_outputs_and_shades_self_weights(tmp_path):
    substrate = {
        "input_coords": [[-1, -1], [1, -1]],
        "neuron_coords": [[-1, 1], [1, 1]],
        "outputs": [0, 1],
        "coordinates": "cartesian",
    }
    network = {"w_in": [[1.0, -1.0], [0.5, 0.0]], "w_rec": [[2.0, 0.0], [-1.0, -2.0]]}
    pixels = picture(draw_network(network, substrate, tmp_path / "n.png", "t", ["L", "R"]))
    red = (pixels[..., 0] > 150) & (pixels[..., 2] < 90)
    blue = (pixels[..., 2] > 150) & (pixels[..., 0] < 90)
    assert red.sum() > 100 and blue.sum() > 100


def test_show_bad_input(tmp_path, capsys):
    assert main(["show", str(tmp_path)]) == 2
    assert "does not exist" in capsys.readouterr().err


@requires_vivae
def test_hyperneat_cppn_and_network(tmp_path, capsys):
    from hyper_trainers.algorithms import ALGORITHMS

    if "hyperneat" not in ALGORITHMS:
        pytest.skip("hyperneat is not registered yet")
    run = tmp_path / "run"
    assert (
        main(["--algo", "hyperneat", "--pop-size", "6", "--generations", "1", "--out", str(run)])
        == 0
    )
    assert main(["show", str(run)]) == 0
    picture(run / "network.png")
    picture(run / "network-cppn.png")


def test_formulas_are_printed_from_the_trees_not_the_stored_text():
    tree = Call("add", (Var(2), Call("sqrt_abs", (Call("mul", (Const(-1.0), Const(-1.0))),))))
    written_before = {"formula": "x3 + sqrt(abs((-1)*(-1)))", "latex": r"x_{3}"}
    shown = formulas_of({"input": {**written_before, "tree": trees.to_json(tree)}})
    assert shown["input"]["formula"] == "x3 + 1" and shown["input"]["latex"] == "x_{3} + 1"
    assert formulas_of({"bias": written_before}) == {"bias": written_before}  # no tree: as stored


@pytest.fixture(scope="module")
def cmaes_run(tmp_path_factory) -> Path:
    run = tmp_path_factory.mktemp("show") / "run"
    args = "--env CartPole-v1 --algo cmaes --pop-size 4 --generations 2"
    assert main([*args.split(), "--out", str(run)]) == 0
    return run


def refused(capsys, argv: list[str], message: str) -> None:
    capsys.readouterr()
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1 and "Traceback" not in err, err


def test_show_refuses_before_drawing(cmaes_run, tmp_path, capsys):
    refused(capsys, ["show", str(cmaes_run), "--out", "/missing/x.png"], "folder '/missing'")
    refused(capsys, ["show", str(cmaes_run), "--generation", "-2"], "must be at least 0")
    refused(capsys, ["show", str(cmaes_run), "--out", str(tmp_path / "x.jpg")], "end in .png")
    assert not (cmaes_run / "network.png").exists() and not list(tmp_path.iterdir())


@pytest.mark.parametrize(
    ("change", "message"),
    [
        (lambda b: b.pop("network"), "best.json': no field 'network'"),
        (lambda b: b["network"].update(w_in=[[0.0]]), "field 'network.w_in' must be a finite"),
        (lambda b: b.update(fitness="good"), "field 'fitness' must be a number or null"),
    ],
)
def test_show_checks_best_json(cmaes_run, tmp_path, capsys, change, message):
    import json
    import shutil

    run = Path(shutil.copytree(cmaes_run, tmp_path / "copy"))
    best = json.loads((run / "best.json").read_text())
    change(best)
    (run / "best.json").write_text(json.dumps(best))
    refused(capsys, ["show", str(run)], message)
    assert not (run / "network.png").exists()


def test_show_of_a_config_that_is_not_a_run(tmp_path, capsys):
    saved = '{"package": "vivae-hyper", "config": {"algorithm": {"name": "cmaes"}, "env": 3}}'
    (tmp_path / "config.json").write_text(saved)
    refused(capsys, ["show", str(tmp_path)], "field 'config.env' must be an object")
