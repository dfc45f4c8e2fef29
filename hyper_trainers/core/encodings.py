"""Encodings: how a genotype becomes network parameters on a substrate.

``decode(genotypes, substrate) -> NetworkParams`` is the only thing the Trainer asks of an
encoding. A direct encoding reads one number per connection; an indirect encoding (HyperNEAT's
CPPN, HyperGP's CPPFs) supplies, per connection group, a function over that group's coordinate
tuples, which :func:`decode_weight_functions` queries and passes through the weight mapping.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from typing import Any, Protocol, TypeVar

import numpy as np

from hyper_trainers.core.network import NetworkParams
from hyper_trainers.core.substrate import Substrate
from hyper_trainers.core.weight_mapping import WeightMapping

G = TypeVar("G")

#: A weight function: coordinate tuples (n, 4) as (x1, y1, x2, y2) → raw outputs (n,).
WeightFunction = Callable[[np.ndarray], np.ndarray]


class Encoding(Protocol[G]):
    """Genotype → network parameters, its JSON form both ways, and a readable form."""

    def decode(self, genotypes: Sequence[G], substrate: Substrate) -> NetworkParams: ...

    def to_json(self, genotype: G) -> Any: ...

    def from_json(self, data: Any) -> G:
        """Inverse of :meth:`to_json` (checkpoints, ``best.json``, ``replay --generation``)."""
        ...

    def size(self, genotype: G) -> int:
        """The genotype's number of genes: what comparing encodings across resolutions counts."""
        ...

    def describe(self, genotype: G) -> str | None:
        """The genotype in words for the end-of-run print (None: nothing readable)."""
        ...

    def neuron_coords(self, genotype: G, substrate: Substrate) -> np.ndarray | None:
        """(N, 2) positions of the decoded network's neurons where the genotype places them
        (ES-HyperNEAT's hidden neurons; ``show`` draws them there), else None."""
        ...


class DirectEncoding:
    """A genotype is the flat vector of every connection weight and bias (the substrate's
    :attr:`~Substrate.n_parameters`), used as is: the paper's direct-encoding contrast."""

    def decode(self, genotypes: Sequence[np.ndarray], substrate: Substrate) -> NetworkParams:
        """Each genotype is the substrate's flat parameter vector, used as is."""
        return substrate.assemble(np.stack([np.asarray(g, np.float64) for g in genotypes]))

    def to_json(self, genotype: np.ndarray) -> list[float]:
        """The weights as a list of floats."""
        return np.asarray(genotype, np.float64).tolist()

    def from_json(self, data: Any) -> np.ndarray:
        """Inverse of :meth:`to_json`."""
        return np.asarray(data, dtype=np.float64)

    def size(self, genotype: np.ndarray) -> int:
        """One gene per weight and bias: grows with the substrate."""
        return int(np.asarray(genotype).size)

    def describe(self, genotype: np.ndarray) -> None:
        """Nothing to read: the weights are the network (``show`` draws it)."""
        return None

    def neuron_coords(self, genotype: np.ndarray, substrate: Substrate) -> None:
        """The substrate's own."""
        return None


def decode_weight_functions(
    functions: Sequence[Mapping[str, WeightFunction]],
    substrate: Substrate,
    mapping: WeightMapping | None = None,
    group_mappings: Mapping[str, WeightMapping] | None = None,
) -> NetworkParams:
    """Query every individual's per-group functions at the substrate's coordinates.

    Args:
        functions: one mapping group name → weight function per individual.
        substrate: supplies the coordinates (``query_coords``) and the scatter (``assemble``).
        mapping: raw output → weight; the substrate's own (:attr:`Substrate.mapping`) by default.
        group_mappings: the groups mapped otherwise (HyperNEAT's links under an LEO).
    """
    mapping = mapping or substrate.mapping
    coords = {g.name: substrate.query_coords(g.name) for g in substrate.groups}
    raw = {
        name: np.stack(
            [np.broadcast_to(np.asarray(f[name](c), np.float64), (len(c),)) for f in functions]
        )
        for name, c in coords.items()
    }
    if not group_mappings:
        return substrate.assemble(raw, mapping)
    return substrate.assemble({n: group_mappings.get(n, mapping)(a) for n, a in raw.items()})
