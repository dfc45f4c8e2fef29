"""CPPF decoding: HyperGP's encoding, the same substrate query as HyperNEAT's CPPNs.

Each individual's trees are evaluated at their group's coordinate tuples
(``substrate.query_coords``) and passed through the weight mapping by
:func:`~hyper_trainers.core.encodings.decode_weight_functions`, exactly as a CPPN's outputs
would be.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from functools import partial
from typing import Any

from hyper_trainers.core.encodings import decode_weight_functions
from hyper_trainers.core.network import NetworkParams
from hyper_trainers.core.substrate import Substrate
from hyper_trainers.core.weight_mapping import WeightMapping
from hyper_trainers.gp.individual import Individual
from hyper_trainers.gp.tree import evaluate


@dataclass(frozen=True)
class CPPFEncoding:
    """Individuals (one tree per group) → network parameters.

    Attributes:
        mapping: raw CPPF output → weight; None (the default) uses the substrate's
            (``substrate.weight_threshold``/``weight_amplitude`` of the run config, HyperNEAT's
            0.2 and 3.0 unless changed). CPPF outputs are finite by construction, so nothing
            non-finite can reach the network.
    """

    mapping: WeightMapping | None = None

    def decode(self, genotypes: Sequence[Individual], substrate: Substrate) -> NetworkParams:
        functions = [
            {g: partial(evaluate, ind.trees[g]) for g in (grp.name for grp in substrate.groups)}
            for ind in genotypes
        ]
        return decode_weight_functions(functions, substrate, self.mapping)

    def to_json(self, genotype: Individual) -> dict[str, Any]:
        return genotype.to_json()

    def from_json(self, data: Mapping[str, Any]) -> Individual:
        """Inverse of :meth:`to_json` (the exact trees; the formulas beside them are ignored)."""
        return Individual.from_json(data)

    def size(self, genotype: Individual) -> int:
        """Tree nodes (functions, variables and constants) over all CPPFs."""
        return genotype.size

    def describe(self, genotype: Individual) -> str:
        """One line per CPPF, ``f_<group> = formula``, for the end-of-run print; x1…x4 are the
        substrate's (x1, y1, x2, y2), with x3 = x4 = 0 for the bias group."""
        formulas = genotype.formulas()
        width = max((len(g) for g in formulas), default=0)
        return "\n".join(f"f_{g:<{width}} = {text}" for g, text in formulas.items())

    def neuron_coords(self, genotype: Individual, substrate: Substrate) -> None:
        """The substrate's own."""
        return None
