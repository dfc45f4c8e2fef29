"""Pictures of a genotype and of the network it encodes (behind ``hyper-train show DIR``).

* HyperGP: the CPPFs as text and LaTeX (printed, and typeset in ``<out>-formulas.png``);
* HyperNEAT: the CPPN graph (``<out>-cppn.png``, drawn by :mod:`hyper_trainers.neat.draw`);
* every algorithm: the substrate network (``<out>``), drawn like the paper's Fig. 5: the input
  grid below, the neuron layer above, each connection's strength as line width and its sign as
  colour (red excitatory, blue inhibitory), each neuron's recurrent self-weight as its shade, the
  output (wheel) neurons ringed and named;
* ES-HyperNEAT: the discovered substrate instead (:func:`draw_discovered`): inputs, outputs and
  the hidden neurons its CPPN placed, each where it sits in the plane the search divides.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")

import matplotlib.mathtext  # noqa: E402
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.colors import TwoSlopeNorm  # noqa: E402
from matplotlib.patches import FancyArrowPatch  # noqa: E402

from hyper_trainers.algorithms import ALGORITHMS  # noqa: E402
from hyper_trainers.evolution.replay import load_controller, load_prepared
from hyper_trainers.neat import draw as neat_draw  # noqa: E402
from hyper_trainers.runs.atomic import atomic_save_figure  # noqa: E402
from hyper_trainers.runs.replay import ReplayError  # noqa: E402
from hyper_trainers.runs.saved import read_json, run_config  # noqa: E402

PROG = "hyper-train show"
POSITIVE, NEGATIVE = "#c0392b", "#2e6fb7"


def output_names(names: Sequence[str] | None, n_outputs: int) -> list[str]:
    """The output neurons' names in pictures: the env's ``action_names`` trait (ViVAE's two
    wheels) where it names each output, else ``out k``."""
    if names is not None and len(names) == n_outputs:
        return list(names)
    return [f"out {k}" for k in range(n_outputs)]


def _layout(coords: np.ndarray, mode: str) -> np.ndarray:
    """Plane positions: polar (r, θ) as θ to the right and r upwards, as in Fig. 5."""
    coords = np.asarray(coords, float).reshape(-1, 2)
    if mode == "polar":
        return np.column_stack([coords[:, 1], coords[:, 0]])
    return coords


def _spread(points: np.ndarray) -> np.ndarray:
    """Scale to [-1, 1] per axis (a single value stays at 0)."""
    lo, hi = points.min(axis=0), points.max(axis=0)
    span = np.where(hi > lo, hi - lo, 1.0)
    return np.where(hi > lo, 2 * (points - lo) / span - 1, 0.0)


def _connection(ax: Any, a: np.ndarray, b: np.ndarray, w: float, peak: float, curved: bool) -> None:
    """One connection: width and opacity its strength, colour its sign (recurrent: curved)."""
    if w == 0.0:
        return
    ax.add_patch(
        FancyArrowPatch(
            tuple(a),
            tuple(b),
            connectionstyle="arc3,rad=0.25" if curved else "arc3,rad=0",
            arrowstyle="-|>" if curved else "-",
            mutation_scale=8,
            lw=0.3 + 3.2 * abs(w) / peak,
            color=POSITIVE if w > 0 else NEGATIVE,
            alpha=0.25 + 0.6 * abs(w) / peak,
            shrinkA=7,
            shrinkB=7,
            zorder=1,
        )
    )


def _draw_neurons(
    fig: Any,
    ax: Any,
    points: tuple[np.ndarray, np.ndarray],
    w_rec: np.ndarray,
    outputs: Sequence[int],
    output_names: Sequence[str],
) -> None:
    """The neurons shaded by their self-weight, the inputs as squares, the outputs ringed and
    named."""
    inputs, neurons = points
    self_w = np.diag(w_rec) if w_rec.size else np.zeros(len(neurons))
    span = float(np.abs(self_w).max(initial=0)) or 1.0  # no self-weights: a plain ±1 scale
    shade = ax.scatter(
        neurons[:, 0],
        neurons[:, 1],
        s=380,
        c=self_w,
        cmap="RdBu_r",
        norm=TwoSlopeNorm(0.0, -span, span),
        edgecolors="black",
        linewidths=1.0,
        zorder=3,
    )
    ax.scatter(inputs[:, 0], inputs[:, 1], s=140, marker="s", c="#dddddd", edgecolors="black",
               zorder=3)  # fmt: skip
    for o, name in zip(outputs, output_names, strict=False):
        x, y = neurons[o]
        ax.scatter([x], [y], s=900, facecolors="none", edgecolors="#2c7a2c", linewidths=2.5,
                   zorder=4)  # fmt: skip
        side = -1 if x <= 0 else 1
        ax.annotate(name, (x, y), xytext=(side * 24, 0), textcoords="offset points",
                    ha="right" if side < 0 else "left", va="center", color="#2c7a2c",
                    fontsize=10, weight="bold")  # fmt: skip
    fig.colorbar(shade, ax=ax, shrink=0.6, label="neuron self-weight (recurrent)")


def draw_network(
    network: dict[str, Any],
    substrate: dict[str, Any],
    out: Path,
    title: str,
    output_names: Sequence[str],
) -> Path:
    """The substrate network of ``best.json`` (``w_in``, ``w_rec``, ``bias``) as a PNG."""
    w_in, w_rec = np.asarray(network["w_in"], float), np.asarray(network["w_rec"], float)
    mode = substrate.get("coordinates", "layout")
    inputs = _spread(_layout(np.asarray(substrate["input_coords"]), mode))
    neurons = _spread(_layout(np.asarray(substrate["neuron_coords"]), mode))
    inputs = inputs * [1.0, 0.5] + [0.0, -1.2]  # the input grid below ...
    neurons = neurons * [1.0, 0.5] + [0.0, 1.2]  # ... the neuron layer above
    peak = max(float(np.abs(w_in).max(initial=0)), float(np.abs(w_rec).max(initial=0)), 1e-9)

    fig, ax = plt.subplots(figsize=(8, 6.5), dpi=120)
    for i in range(len(neurons)):
        for j in range(len(inputs)):
            _connection(ax, inputs[j], neurons[i], w_in[i, j], peak, curved=False)
        for j in range(len(neurons)):
            if i != j:
                _connection(ax, neurons[j], neurons[i], w_rec[i, j], peak, curved=True)
    _draw_neurons(fig, ax, (inputs, neurons), w_rec, list(substrate["outputs"]), output_names)
    shape = substrate.get("input_shape", [len(inputs)])
    ax.text(-2.45, -1.2, f"inputs\n{' x '.join(map(str, shape))}", ha="left", va="center")
    ax.text(-2.45, 1.2, f"neurons\n{len(neurons)}", ha="left", va="center")
    ax.plot([], [], color=POSITIVE, lw=2, label="positive weight")
    ax.plot([], [], color=NEGATIVE, lw=2, label="negative weight")
    ax.legend(loc="center right", fontsize=8, frameon=False)
    ax.set_xlim(-2.5, 1.9)
    ax.set_ylim(-1.9, 1.9)
    ax.set_aspect("equal")
    ax.axis("off")
    nonzero = int(np.count_nonzero(w_in) + np.count_nonzero(w_rec))
    ax.set_title(f"{title}\n{nonzero} of {w_in.size + w_rec.size} connections expressed "
                 "(biases not drawn)", fontsize=10)  # fmt: skip
    fig.tight_layout()
    atomic_save_figure(fig, out)
    plt.close(fig)
    return Path(out)


def draw_discovered(
    network: dict[str, Any],
    substrate: dict[str, Any],
    neuron_coords: np.ndarray,
    out: Path,
    title: str,
    output_names: Sequence[str],
) -> Path:
    """An evolvable substrate's network (ES-HyperNEAT) as a PNG: every node at its coordinates
    in the searched plane (polar ones as θ to the right, r upwards), inputs as squares, hidden
    neurons as dots, the outputs ringed and named; connections as arrows, red positive and blue
    negative, their width and opacity growing with |w|, self-connections as rings."""
    w_in, w_rec = np.asarray(network["w_in"], float), np.asarray(network["w_rec"], float)
    mode = substrate.get("coordinates", "layout")
    inputs = _layout(np.asarray(substrate["input_coords"]), mode)
    neurons = _layout(np.asarray(neuron_coords), mode)
    outputs = list(substrate["outputs"])
    peak = max(float(np.abs(w_in).max(initial=0)), float(np.abs(w_rec).max(initial=0)), 1e-9)
    fig, ax = plt.subplots(figsize=(7.5, 7), dpi=120)

    def arrow(a: np.ndarray, b: np.ndarray, w: float) -> None:
        strength = abs(w) / peak
        ax.add_patch(
            FancyArrowPatch(
                tuple(a), tuple(b), arrowstyle="-|>", mutation_scale=7, shrinkA=4, shrinkB=4,
                connectionstyle="arc3,rad=0.12", lw=0.3 + 2.2 * strength,
                color=POSITIVE if w > 0 else NEGATIVE, alpha=0.2 + 0.6 * strength, zorder=1,
            )
        )  # fmt: skip

    for i, j in zip(*np.nonzero(w_in), strict=True):
        arrow(inputs[j], neurons[i], float(w_in[i, j]))
    for i, j in zip(*np.nonzero(w_rec), strict=True):
        if i == j:
            strength = float(abs(w_rec[i, i]) / peak)
            x, y = neurons[i]
            ax.scatter(x, y, s=260, facecolors="none", zorder=2, alpha=0.3 + 0.6 * strength,
                       edgecolors=POSITIVE if w_rec[i, i] > 0 else NEGATIVE)  # fmt: skip
        else:
            arrow(neurons[j], neurons[i], float(w_rec[i, j]))
    hidden = np.setdiff1d(np.arange(len(neurons)), outputs)
    used = np.flatnonzero(np.any(w_rec != 0, axis=0) | np.any(w_rec != 0, axis=1))
    used = np.union1d(used, np.flatnonzero(np.any(w_in != 0, axis=1)))
    shown = np.intersect1d(hidden, used)  # padding and unconnected neurons are not drawn
    ax.scatter(inputs[:, 0], inputs[:, 1], s=110, marker="s", c="#dddddd", edgecolors="black",
               zorder=3, label="input")  # fmt: skip
    ax.scatter(neurons[shown, 0], neurons[shown, 1], s=60, c="#444444", zorder=3,
               label=f"hidden ({len(shown)})")  # fmt: skip
    for o, name in zip(outputs, output_names, strict=False):
        x, y = neurons[o]
        ax.scatter([x], [y], s=420, facecolors="#ffffff", edgecolors="#2c7a2c", linewidths=2.5,
                   zorder=4)  # fmt: skip
        ax.annotate(name, (x, y), xytext=(0, 14), textcoords="offset points", ha="center",
                    color="#2c7a2c", fontsize=10, weight="bold")  # fmt: skip
    ax.plot([], [], color=POSITIVE, lw=2, label="positive weight")
    ax.plot([], [], color=NEGATIVE, lw=2, label="negative weight")
    ax.legend(loc="upper left", bbox_to_anchor=(1.0, 1.0), fontsize=8, frameon=False)
    everything = np.vstack([inputs, neurons])
    lo, hi = everything.min(axis=0) - 0.2, everything.max(axis=0) + 0.2
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_aspect("equal")
    labels = ("θ (normalised)", "r (normalised)") if mode == "polar" else ("x", "y")
    ax.set_xlabel(labels[0])
    ax.set_ylabel(labels[1])
    nonzero = int(np.count_nonzero(w_in) + np.count_nonzero(w_rec))
    ax.set_title(f"{title}\n{len(shown)} hidden neurons discovered, {nonzero} connections",
                 fontsize=10)  # fmt: skip
    fig.tight_layout()
    atomic_save_figure(fig, out, bbox_inches="tight")
    plt.close(fig)
    return Path(out)


def draw_formulas(genotype: dict[str, Any], out: Path, title: str) -> Path:
    """HyperGP's CPPFs typeset with matplotlib's mathtext (text where mathtext cannot)."""
    fig, ax = plt.subplots(figsize=(9, 0.9 + 0.8 * len(genotype)), dpi=120)
    ax.axis("off")
    ax.set_title(title, fontsize=10)
    for k, (group, entry) in enumerate(genotype.items()):
        y = 1.0 - (k + 0.5) / len(genotype)
        text = rf"$f_{{\mathrm{{{group}}}}} = {entry['latex']}$"
        try:
            matplotlib.mathtext.MathTextParser("path").parse(text)
        except ValueError:
            text = f"f_{group} = {entry['formula']}"
        ax.text(0.01, y, text, fontsize=13, va="center", transform=ax.transAxes)
    atomic_save_figure(fig, out, bbox_inches="tight")
    plt.close(fig)
    return Path(out)


def sibling(out: Path, name: str) -> Path:
    """Where a picture that goes beside ``out`` is written: ``<out stem>-<name>.png``."""
    return out.with_name(f"{out.stem}-{name}.png")


def formulas_of(genotype: dict[str, Any]) -> dict[str, Any]:
    """A HyperGP genotype's formulas as this version prints them, from each group's exact tree
    where the run folder holds one, so that runs written by older versions read the same."""
    from hyper_trainers.gp import tree as trees
    from hyper_trainers.gp.symbolic import formula

    shown = {}
    for group, entry in genotype.items():
        if "tree" in entry:
            printed = formula(trees.from_json(entry["tree"]))
            entry = {**entry, "formula": printed.text, "latex": printed.latex}
        shown[group] = entry
    return shown


def show_run(folder: Path, out: Path | None = None, generation: int | None = None) -> list[str]:
    """Draw a run's best (or generation ``generation``'s best) network to ``out`` (default
    ``folder/network.png``) and its genotype beside it; returns the lines to print (formulas,
    notes, the pictures written). Bad input (a folder that is not a run, a field of its JSON
    missing or of the wrong type or shape) raises :class:`ReplayError` naming the file."""
    folder = Path(folder)
    config = run_config(folder)
    if config["algorithm"]["name"] not in ALGORITHMS:  # PPO's MLP policy is no substrate
        raise ReplayError(
            f"a {config['algorithm']['name']} run has no substrate network to draw "
            "(hyper-train show draws evolution runs)"
        )
    out = Path(out) if out is not None else folder / "network.png"
    if out.suffix.lower() != ".png":
        raise ReplayError(f"--out must end in .png, got '{out}'")
    prepared = load_prepared(folder)  # the config checked, the substrate rebuilt from it
    substrate = prepared.adapter.substrate
    described = substrate.describe()
    controller = load_controller(folder, prepared, generation)  # fields checked
    path = (
        folder / "best.json"
        if generation is None
        else folder / "generations" / f"{generation:06d}.json"
    )
    genotype = read_json(path).get("genotype")
    assert controller.params is not None, "an evolution run's controller is a network"
    network = {"outputs": described["outputs"], **controller.params.to_json(0)}
    fitness, shown = controller.fitness, controller.generation

    algo, env_id = config["algorithm"]["name"], config["env"]["id"]
    shown_fitness = "n/a" if fitness is None else f"{fitness:.4g}"
    title = f"{algo} on {env_id}, generation {shown}, fitness {shown_fitness}"
    if config["env"].get("robots") == "all":
        title += " (team: every robot)"
    names = output_names(prepared.traits.action_names, len(described["outputs"]))
    lines: list[str] = []
    if config["env"].get("robots") == "all":
        lines.append(
            f"{PROG}: env.robots=all: the network drives every robot of the scenario, each with "
            "its own state; the fitness is the robots' mean"
        )
    written = [_network_picture(prepared, genotype, path, network, out, title, names)]
    lines += _genotype_pictures(prepared, genotype, path, out, title, names, written)
    lines += [f"picture {path}" for path in written]
    return lines


def _network_picture(
    prepared: Any,
    genotype: Any,
    path: Path,
    network: dict[str, Any],
    out: Path,
    title: str,
    names: Sequence[str],
) -> Path:
    """The decoded network: where its genotype places the neurons (ES-HyperNEAT), else on the
    substrate (NEAT's hidden neurons in a row below)."""
    substrate = prepared.adapter.substrate
    described = substrate.describe()
    coords = None
    if prepared.algorithm.places_neurons and isinstance(genotype, dict):  # ES-HyperNEAT's
        try:
            coords = prepared.algorithm.neuron_coords(
                prepared.algorithm.genotype_from_json(genotype), substrate
            )
        except Exception as error:  # untrusted: whatever the genome reader trips over
            raise ReplayError(
                f"'{path}': field 'genotype' is not a genotype of this run "
                f"({type(error).__name__}: {error})"
            ) from None
    if coords is not None:
        coords = np.vstack([coords, np.zeros((len(network["w_in"]) - len(coords), 2))])
        return draw_discovered(network, described, coords, out, title, names)
    if len(network["w_in"]) > described["neurons"]:  # NEAT's hidden neurons: a row below
        extra = len(network["w_in"]) - described["neurons"]
        across, low = np.linspace(-1, 1, extra + 2)[1:-1], np.full(extra, -1.0)
        polar = described.get("coordinates") == "polar"  # (r, θ): the lowest ring
        row = np.column_stack([low, across] if polar else [across, low])
        described = {**described, "neuron_coords": [*described["neuron_coords"], *row]}
    return draw_network(network, described, out, title, names)


def _genotype_pictures(
    prepared: Any,
    genotype: Any,
    path: Path,
    out: Path,
    title: str,
    names: Sequence[str],
    written: list[Path],
) -> list[str]:
    """The genotype beside the network: HyperGP's formulas (printed and typeset), a NEAT
    genome's graph (HyperNEAT's CPPN, NEAT's network); appends the pictures to ``written``
    and returns the lines to print."""
    lines: list[str] = []
    if isinstance(genotype, dict) and all(
        isinstance(v, dict) and "latex" in v for v in genotype.values()
    ):  # HyperGP: one formula per connection group
        try:
            genotype = formulas_of(genotype)
            if not all(isinstance(e.get("formula"), str) for e in genotype.values()):
                raise TypeError("a formula that is not a string")
        except Exception as error:  # untrusted: whatever the tree reader trips over
            raise ReplayError(
                f"'{path}': field 'genotype' holds no readable formulas "
                f"({type(error).__name__}: {error})"
            ) from None
        for group, entry in genotype.items():
            lines.append(f"f_{group} = {entry['formula']}")
        for group, entry in genotype.items():
            lines.append(f"latex f_{{{group}}} = {entry['latex']}")
        written.append(draw_formulas(genotype, sibling(out, "formulas"), title))
    elif isinstance(genotype, dict):  # a NEAT genome: HyperNEAT's CPPN or NEAT's network
        cppn = "outputs" in genotype
        try:
            genome = prepared.algorithm.genotype_from_json(genotype)
            outputs = (
                {k: f"f_{g}" for k, g in enumerate(genotype["outputs"])}
                if cppn
                else dict(enumerate(names))
            )
            picture = sibling(out, "cppn" if cppn else "genome")
            written.append(neat_draw.draw(genome, picture, outputs))
        except Exception as error:  # drawing the genome is a bonus; the network is drawn anyway
            lines.append(f"{PROG}: note: cannot draw the genome: {type(error).__name__}: {error}")
    else:
        algo = prepared.config.algorithm.name
        lines.append(f"{PROG}: {algo} has a direct encoding: the network is the genotype")
    return lines
