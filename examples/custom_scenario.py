"""Train on a scenario of your own: an SVG drawn here (as Inkscape would save it), then a run.

``python examples/custom_scenario.py --out runs/ring`` writes ``ring.svg`` (a road ring on grass,
one robot on it), checks it with ``vivae_gym.load_scenario``, saves a picture of it, and trains
HyperGP on it with ``hyper-train`` (``env.kwargs.scenario`` takes a file path).
"""

from __future__ import annotations

import argparse
from pathlib import Path

import vivae_gym
from hyper_trainers.cli import main as hyper_train
from vivae_gym.rendering import render_scenario, save_png

SVG = """<?xml version="1.0" encoding="UTF-8" standalone="no"?>
<svg xmlns="http://www.w3.org/2000/svg"
     xmlns:inkscape="http://www.inkscape.org/namespaces/inkscape"
     width="400" height="400" viewBox="0 0 400 400" version="1.1">
  <g inkscape:groupmode="layer" inkscape:label="Ground">
    <rect inkscape:label="Grass" x="0" y="0" width="400" height="400" style="fill:#4f9a2f"/>
    <path inkscape:label="Road" style="fill:#3c3c3c;fill-rule:evenodd"
          d="M 40,200 A 160,160 0 1 1 360,200 A 160,160 0 1 1 40,200 Z
             M 80,200 A 120,120 0 1 0 320,200 A 120,120 0 1 0 80,200 Z"/>
  </g>
  <g inkscape:groupmode="layer" inkscape:label="Robots">
    <rect inkscape:label="Robot" x="54" y="194" width="12" height="12"/>
  </g>
</svg>
"""


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="runs/ring")
    parser.add_argument("--generations", type=int, default=3)
    args = parser.parse_args()
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    svg = out.parent / "ring.svg"
    svg.write_text(SVG, encoding="utf-8")
    scenario = vivae_gym.load_scenario(svg)  # refuses a bad file, naming the element
    pose = scenario.robots[0]
    print(f"{scenario.name}: {scenario.width:g} x {scenario.height:g} px, robot at {pose}")
    save_png(render_scenario(scenario), out.parent / "ring.png")
    status = hyper_train(
        [
            "--algo", "hypergp", "--pop-size", "8", "--set", "algorithm.offspring=8",
            "--generations", str(args.generations), "--seed", "1",
            "--set", f"env.kwargs={{scenario: '{svg.resolve()}'}}",
            "--out", str(out),
        ]
    )  # fmt: skip
    raise SystemExit(status)


if __name__ == "__main__":
    main()
