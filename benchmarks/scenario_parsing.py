"""Scenario parsing: how long the loader takes to refuse each kind of hostile SVG file.

Run with ``python benchmarks/scenario_parsing.py`` (about 20 s; ``--repeats 1`` for a rough
figure). Prints, for each hostile document, its size, the CPU seconds (best of ``--repeats``) the
loader took to refuse it and the first words of its error; then the load time of the bundled
scenarios, raster included, for scale. The unit tests bound the same refusals by work (elements
looked at, walk visits, calls, memory), which a slower machine does not change; the seconds are
here. Only the public API is used, so the script also measures an older checkout
(``PYTHONPATH=/path/to/checkout python benchmarks/scenario_parsing.py``).
"""

from __future__ import annotations

import argparse
import time

from vivae_gym.raster import friction_raster
from vivae_gym.scenario import SCENARIOS, ScenarioError, parse_scenario

ROBOT = '<rect inkscape:label="Robot" x="4" y="4" width="12" height="12"/>'


def document(body: str, size: str = 'width="100" height="80"') -> str:
    return (
        '<svg xmlns="http://www.w3.org/2000/svg" '
        'xmlns:inkscape="http://www.inkscape.org/namespaces/inkscape" '
        f"{size}>{ROBOT}{body}</svg>"
    )


def levels(count: int, fan_out: int) -> str:
    """Groups a1 ... a{count}, each holding ``fan_out`` clones of the one before."""
    return "".join(
        f'<g id="a{i}">' + f'<use href="#a{i - 1}"/>' * fan_out + "</g>"
        for i in range(1, count + 1)
    )


def hostile() -> dict[str, str]:
    """Name -> a hostile document: refused, or (the last two) accepted at a bounded cost."""
    road = '<rect id="a0" inkscape:label="Road" width="10" height="10"/>'
    chain = "".join(f'<g id="c{i}"><use href="#c{i + 1}"/></g>' for i in range(150))
    laughs = "".join(
        f'<!ENTITY l{i} "{"".join(f"&l{i - 1};" for _ in range(10))}">' for i in range(1, 10)
    )
    zigzag = " ".join(f"{i % 1000},{16000 * (i % 2)}" for i in range(20_000))
    return {
        "<use> bomb, 10^8 clones": document(
            f'<defs><g id="a0"/>{levels(8, 10)}</defs><use href="#a8"/>'
        ),
        "<use> bomb, 10^30 clones": document(
            f'<defs><g id="a0"/>{levels(30, 10)}</defs><use href="#a30"/>'
        ),
        "<use> bomb, 22^3 labelled shapes": document(
            f'<defs>{road}{levels(3, 22)}</defs><use href="#a3"/>'
        ),
        "<use> chain, 150 deep": document(f'<defs>{chain}<g id="c150"/></defs><use href="#c0"/>'),
        "<use> loop inside a bomb": document(
            f'<defs><g id="a0"><use href="#a9"/></g>{levels(9, 10)}</defs><use href="#a9"/>'
        ),
        "nesting, 200 000 deep": document("<g>" * 200_000 + "</g>" * 200_000),
        "100 001 elements": document("<rect/>" * 100_001),
        "10 001 shapes in a group": document(
            '<g inkscape:label="Road">' + '<rect width="3" height="3"/>' * 10_001 + "</g>"
        ),
        "path data, 6 MB": document(
            '<path inkscape:label="Road" d="M 0 0 ' + "L 1 1 " * 1_000_000 + 'z"/>'
        ),
        "curves too fine to flatten": document(
            '<path inkscape:label="Road" d="M 0 0 ' + "c 9e5 9e5 -9e5 9e5 1 1 " * 20_000 + '"/>'
        ),
        "raster too complex": document(
            f'<polygon inkscape:label="Road" points="{zigzag}"/>',
            size='width="1024" height="16000"',
        ),
        "page 16384 x 16384": document("", size='width="16384" height="16384"'),
        "billion laughs": f'<?xml version="1.0"?><!DOCTYPE svg [<!ENTITY l0 "lol">{laughs}]>'
        "<svg>&l9;</svg>",
        "9 kB transform, 40 000 clones": document(
            f'<defs><g id="a0" transform="{"translate(1,0) " * 600}"/>{levels(2, 200)}</defs>'
            '<use href="#a2"/>'
        ),
        "9 kB style, 40 000 clones": document(
            f'<defs><g id="a0" style="{"fill:#000;" * 900}"/>{levels(2, 200)}</defs>'
            '<use href="#a2"/>'
        ),
    }


def cpu_seconds(run, repeats: int) -> float:
    best = float("inf")
    for _ in range(repeats):
        start = time.process_time()
        run()
        best = min(best, time.process_time() - start)
    return best


def refusal(text: str) -> str:
    """The loader's error for ``text``, without the file name."""
    try:
        parse_scenario(text, "bench.svg")
    except ScenarioError as exc:
        return str(exc).removeprefix("bench.svg: ")
    return "(accepted)"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    print(f"{'hostile document':34} {'size':>9} {'CPU s':>7}  error")
    for name, text in hostile().items():
        seconds = cpu_seconds(lambda text=text: refusal(text), args.repeats)
        print(f"{name:34} {len(text):>9,} {seconds:7.3f}  {refusal(text)[:60]}")
    print(f"\n{'bundled scenario (load + raster)':34} {'size':>9} {'CPU s':>7}")
    for name, path in SCENARIOS.items():
        data = path.read_bytes()

        def load(data=data, name=name) -> None:
            friction_raster(parse_scenario(data, name))  # a new scenario: no cached raster

        print(f"{name:34} {len(data):>9,} {cpu_seconds(load, args.repeats):7.3f}")


if __name__ == "__main__":
    main()
