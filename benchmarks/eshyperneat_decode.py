"""ES-HyperNEAT's decoding: time per genome, ours against MultiNEAT's, in one run.

The same CPPN functions in both: the cross-check's CPPNs (``tests/hyper_trainers/
multineat_cppn.py``), which decode to the same nodes and bit-identical weights in both libraries
(``tests/hyper_trainers/core/test_evolvable_substrate.py``). MultiNEAT's time is one call of
``Genome.BuildESHyperNEATPhenotype`` on a genome, substrate and parameters built beforehand (C++:
it builds the genome's CPPN network, then its quadtree queries it point by point, eight
activations each); ours runs :func:`hyper_trainers.core.evolvable_substrate.discover` with
the same CPPN as a numpy function (each node's sum in link order, numpy's exp, tanh and sin),
which queries a whole level of every tree of a step at once. Substrate: 3 inputs on y = −1, 2
outputs on y = 1, and a ViVAE-sized one, 15 inputs on a 3 × 5 grid; MultiNEAT's defaults
(``IterationLevel`` 1; its Width and Height 1.0, our width 2.0: [-1, 1]² in both).

Then what the batch costs: a generation of our own genomes (ES-HyperNEAT's initial population
on CartPole, decoded with its defaults and after a few generations of growth) stepped in one
batched network padded to the largest network, against one network per genome at its own size
(the peer: no padding), both in this run.

Each time is the best of ``--repeat`` turns, the two libraries in alternation. The empty CPPN
(no links) shows each decoder's fixed cost: the search of an initial tree that finds nothing.

Run: ``python benchmarks/eshyperneat_decode.py`` (about a minute; needs ``pip install
multineat``).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests" / "hyper_trainers"))

from multineat_cppn import CPPN, CPPNS  # noqa: E402

from hyper_trainers.core.evolvable_substrate import (  # noqa: E402
    SearchParams,
    discover,
    network_params,
)
from hyper_trainers.core.layouts import cartesian_grid, line  # noqa: E402

NUMPY = {
    "SIGNED_SIGMOID": lambda x, a, b: (1.0 / (1.0 + np.exp(-a * x - b)) - 0.5) * 2.0,
    "TANH": lambda x, a, b: np.tanh(x * a),
    "SIGNED_GAUSS": lambda x, a, b: (np.exp(-a * x * x + b) - 0.5) * 2.0,
    "SIGNED_SINE": lambda x, a, b: np.sin(x * a + b),
    "LINEAR": lambda x, a, b: x + b,
    "ABS": lambda x, a, b: np.abs(x + b),
}
COORDINATES = {1: 0, 2: 1, 4: 2, 5: 3}

#: the cross-check's CPPNs and an empty one (no links: 0 everywhere, nothing to find), where
#: what is measured is each decoder's fixed cost
CASES = {**CPPNS, "empty": CPPN({}, (("TANH", 1.0, 0.0),), [])}

SUBSTRATES = {
    "3 in, 2 out": (line(3, y=-1.0), line(2, y=1.0)),
    "15 in (3 x 5), 2 out": (cartesian_grid(3, 5), line(2, y=1.0)),
}


def numpy_cppn(cppn: CPPN):
    """The CPPN as MultiNEAT computes it, with numpy's transcendental functions."""
    spec = {**cppn.hidden, 8: cppn.outputs[0]}
    order = [*sorted(cppn.hidden), 8]
    incoming = {k: [(s, w) for s, t, w in cppn.links if t == k] for k in order}

    def f(coords: np.ndarray) -> np.ndarray:
        values = {k: coords[:, j] for k, j in COORDINATES.items()}
        for k in order:
            total = np.zeros(len(coords))
            for s, w in incoming[k]:
                total = total + values[s] * w
            name, a, b = spec[k]
            values[k] = NUMPY[name](total, a, b)
        return values[8]

    return f


def multineat_decoder(cppn: CPPN, inputs: np.ndarray, outputs: np.ndarray):
    """MultiNEAT's decoding of one genome, everything else built once beforehand."""
    import multineat

    params = multineat.Parameters()
    params.Width, params.Height = 1.0, 1.0
    genome, rng = cppn.genome(), multineat.RNG()

    def points(xy: np.ndarray) -> list:
        return [iter([float(x), float(y), 0.0]) for x, y in np.asarray(xy).tolist()]

    substrate = multineat.Substrate(points(inputs), [], points(outputs))

    def run() -> None:
        genome.BuildESHyperNEATPhenotype(multineat.NeuralNetwork(), substrate, params, rng)

    return run


def best_of(repeat: int, run) -> float:
    times = []
    for _ in range(repeat):
        start = time.perf_counter()
        run()
        times.append(time.perf_counter() - start)
    return min(times)


def decode_times(repeat: int) -> None:
    print("decode time per genome (ms), best of", repeat)
    print(f"{'CPPN':14} {'substrate':22} {'hidden':>6} {'links':>6} {'ours':>8} "
          f"{'MultiNEAT':>10} {'MultiNEAT / ours':>17}")  # fmt: skip
    ratios = []
    for name, cppn in CASES.items():
        f = numpy_cppn(cppn)
        for label, (inputs, outputs) in SUBSTRATES.items():
            ours = discover(f, inputs, outputs, SearchParams())
            t_ours = best_of(repeat, lambda f=f, i=inputs, o=outputs: discover(f, i, o))
            t_mn = best_of(repeat, multineat_decoder(cppn, inputs, outputs))
            ratios.append(t_mn / t_ours)
            print(f"{name:14} {label:22} {ours.n_hidden:6d} {ours.n_connections:6d} "
                  f"{1e3 * t_ours:8.2f} {1e3 * t_mn:10.2f} {t_mn / t_ours:17.1f}")  # fmt: skip
    found = ratios[: -len(SUBSTRATES)]  # the CPPNs that find something, without the empty one
    print(
        f"MultiNEAT / ours over the cross-check's CPPNs: geometric mean "
        f"{np.exp(np.mean(np.log(found))):.1f}, median {np.median(found):.1f}"
    )


def batch_costs(repeat: int, generations: int) -> None:
    import gymnasium as gym

    from hyper_trainers.algorithms.eshyperneat import ESHyperNEAT, ESHyperNEATConfig
    from hyper_trainers.core.adapter import SubstrateAdapter
    from hyper_trainers.core.network import BatchedNetwork

    config = ESHyperNEATConfig()
    substrate = ESHyperNEAT.fit(
        SubstrateAdapter.from_env(gym.make("CartPole-v1")).substrate, config
    )
    algo = ESHyperNEAT.create(substrate, config, None, np.random.default_rng(0))
    print(f"\nnetwork steps of a population of 100 (CartPole, {config.steps} updates a step)")
    print(f"{'generation':>10} {'decode ms/genome':>17} {'hidden mean/max':>16} "
          f"{'padded ms':>10} {'per genome ms':>14} {'per genome / padded':>20}")  # fmt: skip
    steps = 100
    for g in range(generations):
        genomes = algo.ask()
        start = time.perf_counter()
        params = algo.encoding.decode(genomes, substrate)
        decode = (time.perf_counter() - start) / len(genomes)
        found = algo.encoding.last[1]
        x = np.random.default_rng(1).uniform(-1, 1, (steps, len(genomes), 1, substrate.n_inputs))

        def padded(params=params, x=x):
            net = BatchedNetwork(params, 1, activation_steps=config.steps)
            for step in x:
                net.step(step)

        def alone(params=params, found=found, x=x):
            nets = [  # each at its own size
                BatchedNetwork(network_params([d]), 1, activation_steps=config.steps) for d in found
            ]
            for step in x:
                for p, net in enumerate(nets):
                    net.step(step[p : p + 1])

        sizes = [d.n_hidden for d in found]
        t_pad, t_alone = best_of(repeat, padded), best_of(repeat, alone)
        print(f"{g:10d} {1e3 * decode:17.2f} {np.mean(sizes):8.1f}/{max(sizes):<7d} "
              f"{1e3 * t_pad / steps:10.3f} {1e3 * t_alone / steps:14.3f} "
              f"{t_alone / t_pad:20.1f}")  # fmt: skip
        fitness = np.array([d.n_connections for d in found], float)  # grow the networks
        algo.tell(fitness)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--repeat", type=int, default=5, help="turns per time (best kept)")
    parser.add_argument("--generations", type=int, default=6, help="generations of the batch part")
    args = parser.parse_args()
    decode_times(args.repeat)
    batch_costs(args.repeat, args.generations)


if __name__ == "__main__":
    main()
