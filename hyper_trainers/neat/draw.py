"""Draw a genome (a CPPN or a direct NEAT network) to SVG or PNG.

With graphviz's ``dot`` on the PATH the drawing is graphviz's layout of :func:`to_dot`;
otherwise matplotlib draws the same graph in layers (inputs at the bottom, each node one layer
above its deepest source, outputs on top). Enabled links only: red positive, blue negative, width
by |weight|.
"""

from __future__ import annotations

import shutil
import subprocess
from collections.abc import Mapping
from pathlib import Path

import numpy as np

from hyper_trainers.neat.genes import NodeKind
from hyper_trainers.neat.genome import Genome

_SHORT = {"bipolar_steep_sigmoid": "bsig", "linear": "lin"}


def node_labels(genome: Genome, outputs: Mapping[int, str] | None = None) -> dict[int, str]:
    """Node key → label: x1 … for inputs, ``bias``, output names, ``h<key>`` + activation."""
    outputs = outputs or {}
    labels: dict[int, str] = {}
    n_in = n_out = 0
    for gene in genome.node_genes():
        act = _SHORT.get(gene.activation, gene.activation)
        if gene.kind == NodeKind.INPUT:
            n_in += 1
            labels[gene.key] = f"x{n_in}"
        elif gene.kind == NodeKind.BIAS:
            labels[gene.key] = "bias"
        elif gene.kind == NodeKind.OUTPUT:
            labels[gene.key] = f"{outputs.get(n_out, f'out{n_out}')}\n{act}"
            n_out += 1
        else:
            labels[gene.key] = f"h{gene.key}\n{act}"
    return labels


def to_dot(genome: Genome, outputs: Mapping[int, str] | None = None) -> str:
    """The genome as a graphviz digraph (inputs in the bottom rank, outputs in the top one)."""
    labels = node_labels(genome, outputs)
    lines = ["digraph cppn {", "  rankdir=BT;", '  node [fontname="Helvetica", fontsize=10];']
    for kind, rank, shape in (
        (NodeKind.INPUT, "source", "box"),
        (NodeKind.OUTPUT, "sink", "doublecircle"),
    ):
        keys = genome.nodes[
            (genome.kinds == kind) | ((genome.kinds == NodeKind.BIAS) & (kind == NodeKind.INPUT))
        ]
        members = " ".join(f"n{k};" for k in keys.tolist())
        lines.append(f"  {{ rank={rank}; node [shape={shape}]; {members} }}")
    for key, label in labels.items():
        text = label.replace("\n", "\\n")
        lines.append(f'  n{key} [label="{text}"];')
    for c in genome.connection_genes():
        if c.enabled:
            colour = "#c0392b" if c.weight >= 0 else "#2e6fba"
            width = 0.5 + 2.0 * min(abs(c.weight), 3.0) / 3.0
            lines.append(
                f'  n{c.source} -> n{c.target} [color="{colour}", penwidth={width:.2f}, '
                f'tooltip="{c.weight:+.3f}"];'
            )
    lines.append("}")
    return "\n".join(lines) + "\n"


def _layers(genome: Genome) -> dict[int, int]:
    """Node key → layer: 0 for inputs, top layer for outputs, else longest path from an input
    (recurrent genomes: hidden nodes on one middle layer)."""
    kinds = dict(zip(genome.nodes.tolist(), genome.kinds.tolist(), strict=True))
    layer = {k: 0 for k, t in kinds.items() if t <= NodeKind.BIAS}
    try:
        order = genome.topological_order()
    except ValueError:
        order = []
        layer |= {k: 1 for k, t in kinds.items() if t == NodeKind.HIDDEN}
    on = genome.enabled
    pairs = list(zip(genome.sources[on].tolist(), genome.targets[on].tolist(), strict=True))
    for key in order:
        if kinds[key] == NodeKind.HIDDEN:
            layer[key] = 1 + max((layer.get(s, 0) for s, t in pairs if t == key), default=0)
    top = 1 + max((v for k, v in layer.items() if kinds[k] == NodeKind.HIDDEN), default=0)
    layer |= {k: top for k, t in kinds.items() if t == NodeKind.OUTPUT}
    return layer


def draw(
    genome: Genome,
    path: str | Path,
    outputs: Mapping[int, str] | None = None,
    *,
    engine: str = "auto",
) -> Path:
    """Write the drawing to ``path`` (``.svg`` or ``.png``).

    Args:
        genome: what to draw.
        path: the file; its suffix picks the format.
        outputs: output index → name (HyperNEAT: ``f_input``, ``f_recurrent``, ``f_bias``).
        engine: ``"dot"``, ``"matplotlib"`` or ``"auto"`` (dot when installed).
    """
    path = Path(path)
    fmt = path.suffix.lstrip(".").lower()
    if fmt not in ("svg", "png"):
        raise ValueError(f"draw to .svg or .png, not '{path.suffix}'")
    if engine not in ("auto", "dot", "matplotlib"):
        raise ValueError(f"engine must be 'auto', 'dot' or 'matplotlib', got '{engine}'")
    dot = shutil.which("dot")
    if engine == "dot" and dot is None:
        raise RuntimeError("graphviz's 'dot' is not installed (apt install graphviz)")
    if dot is not None and engine != "matplotlib":
        subprocess.run(
            [dot, f"-T{fmt}", "-o", str(path)],
            input=to_dot(genome, outputs).encode(),
            check=True,
        )
        return path
    _draw_matplotlib(genome, path, outputs)
    return path


def _draw_matplotlib(genome: Genome, path: Path, outputs: Mapping[int, str] | None) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.patches
    import matplotlib.pyplot as plt

    labels = node_labels(genome, outputs)
    layer = _layers(genome)
    position: dict[int, tuple[float, float]] = {}
    for level in sorted(set(layer.values())):
        keys = [k for k in genome.nodes.tolist() if layer[k] == level]
        for i, k in enumerate(keys):
            position[k] = (i - (len(keys) - 1) / 2, float(level))
    width = max(4.0, 1.2 * max(sum(v == lv for v in layer.values()) for lv in layer.values()))
    fig, ax = plt.subplots(figsize=(width, 1.4 * (max(layer.values()) + 1) + 0.6))
    for c in genome.connection_genes():
        if not c.enabled:
            continue
        (x0, y0), (x1, y1) = position[c.source], position[c.target]
        colour = "#c0392b" if c.weight >= 0 else "#2e6fba"
        lw = 0.5 + 2.0 * min(abs(c.weight), 3.0) / 3.0
        if c.source == c.target:
            ax.add_patch(
                matplotlib.patches.Circle((x0 + 0.15, y0 + 0.15), 0.12, fill=False, ec=colour)
            )
            continue
        rad = 0.3 if y1 <= y0 else 0.0  # recurrent or same-layer links curve
        ax.annotate(
            "",
            xy=(x1, y1),
            xytext=(x0, y0),
            arrowprops={
                "arrowstyle": "-|>",
                "color": colour,
                "lw": lw,
                "shrinkA": 14,
                "shrinkB": 14,
                "connectionstyle": f"arc3,rad={rad}",
            },
        )
    for k, (x, y) in position.items():
        ax.text(
            x,
            y,
            labels[k],
            ha="center",
            va="center",
            fontsize=8,
            bbox={"boxstyle": "round", "fc": "white", "ec": "0.3"},
        )
    xs = np.array([p[0] for p in position.values()])
    ax.set_xlim(xs.min() - 0.8, xs.max() + 0.8)
    ax.set_ylim(-0.6, max(layer.values()) + 0.6)
    ax.axis("off")
    fig.tight_layout()
    fig.savefig(path, format=path.suffix.lstrip("."), dpi=120)
    plt.close(fig)
