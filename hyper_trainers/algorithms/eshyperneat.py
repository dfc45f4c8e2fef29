"""ES-HyperNEAT (``--algo eshyperneat``): NEAT-evolved CPPNs that also place the hidden neurons.

Risi & Stanley (2012): the CPPN's own weight pattern decides where hidden neurons go
(:mod:`hyper_trainers.core.evolvable_substrate`: quadtree division by variance, band pruning,
iterated discovery from the inputs, connection to the outputs, path pruning). Composition, as
HyperNEAT: the same NEAT population (:mod:`hyper_trainers.neat`, Table 1's defaults) evolves
CPPNs with one output, the connection weight (with ``leo``, a link expression after it);
:class:`ESHyperNEATEncoding` decodes each one by searching the plane between the substrate
adapter's inputs and outputs, so any Gymnasium env works, ViVAE's polar layout included (there
the plane is the normalised (r, θ) plane the inputs already sit in). The search's options are
MultiNEAT's defaults.

Networks run in the batched recurrent network, every genome padded to the generation's largest
hidden count (a padded neuron has no connections and changes nothing); ``activation_steps``
synchronous updates per env step (default ``iteration_level + 2``, the longest input → hidden →
… → output chain the search builds) let a step's input reach the outputs within the step.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, fields, replace
from typing import Any, ClassVar

import numpy as np

from hyper_trainers.algorithms.hyperneat import DEFAULT_POP_SIZE, HyperNEATConfig, cppn_spec
from hyper_trainers.core.algorithm import Plan, SearchAlgorithm
from hyper_trainers.core.bounds import MAX_ACTIVATION_STEPS, at_most
from hyper_trainers.core.evolvable_substrate import (
    Discovered,
    SearchParams,
    discover,
    network_params,
)
from hyper_trainers.core.network import NetworkParams
from hyper_trainers.core.substrate import ConnectionGroup, Substrate, SubstrateSizes
from hyper_trainers.neat.activations import CPPN_FUNCTIONS
from hyper_trainers.neat.cppn import FeedForward, cppn_from_json
from hyper_trainers.neat.genome import Genome, describe
from hyper_trainers.neat.population import Population

#: the CPPN's outputs: the connection weight and, with ``leo``, the link expression after it
WEIGHT = "weight"
LEO = "leo"
_SEARCH = SearchParams()
_SEARCH_FIELDS = tuple(f.name for f in fields(SearchParams))
#: the metrics.csv columns of the discovered networks
SIZE_COLUMNS = (
    "hidden_neurons_best",
    "hidden_neurons_mean",
    "connections_best",
    "connections_mean",
    "over_cap",
)


@dataclass(frozen=True)
class ESHyperNEATConfig(HyperNEATConfig):
    """ES-HyperNEAT's options: HyperNEAT's (NEAT with Table 1's defaults), the search's
    (:class:`~hyper_trainers.core.evolvable_substrate.SearchParams`, MultiNEAT's defaults) and:

    Attributes:
        cppn_bias: the CPPN's bias input (MultiNEAT's ``CPPN_Bias``, 1.0).
        activation_steps: synchronous network updates per env step; None = iteration_level + 2.
    """

    # the search's options, with its defaults (SearchParams is where they are set)
    initial_depth: int = _SEARCH.initial_depth
    max_depth: int = _SEARCH.max_depth
    division_threshold: float = _SEARCH.division_threshold
    variance_threshold: float = _SEARCH.variance_threshold
    band_threshold: float = _SEARCH.band_threshold
    iteration_level: int = _SEARCH.iteration_level
    weight_threshold: float = _SEARCH.weight_threshold
    max_weight: float = _SEARCH.max_weight
    center_x: float = _SEARCH.center_x
    center_y: float = _SEARCH.center_y
    width: float = _SEARCH.width
    height: float = _SEARCH.height
    max_hidden: int = _SEARCH.max_hidden
    cppn_bias: float = 1.0
    activation_steps: int | None = None

    def __post_init__(self) -> None:
        super().__post_init__()
        self.search()  # checks the search's options
        if self.activation_steps is not None and self.activation_steps < 1:
            raise ValueError(f"activation_steps must be at least 1, got {self.activation_steps}")
        at_most("algorithm.activation_steps", self.activation_steps, MAX_ACTIVATION_STEPS)
        # unset, the updates per step follow the iteration level
        at_most("algorithm.iteration_level", self.iteration_level, MAX_ACTIVATION_STEPS - 2)

    def search(self) -> SearchParams:
        """The options of the evolvable substrate's search."""
        return SearchParams(**{name: getattr(self, name) for name in _SEARCH_FIELDS})

    @property
    def steps(self) -> int:
        """Network updates per env step."""
        return self.activation_steps or self.iteration_level + 2


class ESHyperNEATEncoding:
    """CPPN genomes → the networks their weight patterns discover on a substrate's inputs and
    outputs (the substrate's other neurons, if any, stay unconnected).

    Args:
        search: the evolvable substrate's options.
        functions: the genomes' activation table (for :meth:`from_json`).
        output_amplitude: the CPPN's output is scaled by this first (Table 1: 1.0).
        cppn_bias: the CPPN's bias input.
    """

    def __init__(
        self,
        search: SearchParams,
        functions: tuple[str, ...] = tuple(CPPN_FUNCTIONS),
        output_amplitude: float = 1.0,
        cppn_bias: float = 1.0,
    ) -> None:
        self.search = search
        self.functions = functions
        self.output_amplitude = output_amplitude
        self.cppn_bias = cppn_bias
        #: the last batch decoded and what each genome discovered (the algorithm's metrics)
        self.last: tuple[list[Genome], list[Discovered]] = ([], [])

    @property
    def outputs(self) -> tuple[str, ...]:
        """The CPPN's outputs by name."""
        return (WEIGHT, LEO) if self.search.leo else (WEIGHT,)

    def weight_function(self, genome: Genome) -> Callable[[np.ndarray], np.ndarray]:
        """The CPPN's weight output over (n, 4) coordinate tuples; with an LEO, (n, 2): the
        weight and the link expression (unscaled)."""
        net = FeedForward(genome, bias=self.cppn_bias)
        scale = self.output_amplitude
        if self.search.leo:
            return lambda coords: net(coords) * np.array([scale, 1.0])
        return lambda coords: scale * net(coords)[:, 0]

    def discover(self, genome: Genome, substrate: Substrate) -> Discovered:
        """What one genome discovers between the substrate's inputs and outputs."""
        outputs = substrate.neuron_coords[substrate.output_indices]
        return discover(self.weight_function(genome), substrate.input_coords, outputs, self.search)

    def decode(self, genotypes: Sequence[Genome], substrate: Substrate) -> NetworkParams:
        found = [self.discover(g, substrate) for g in genotypes]
        self.last = (list(genotypes), found)
        return network_params(
            found, output_indices=substrate.output_indices, n_fixed=substrate.n_neurons
        )

    def neuron_coords(self, genotype: Genome, substrate: Substrate) -> np.ndarray:
        """(N, 2) coordinates of the decoded network's neurons: the substrate's, then the hidden
        ones the genome discovered (``show`` draws them there)."""
        return np.vstack([substrate.neuron_coords, self.discover(genotype, substrate).hidden])

    def to_json(self, genotype: Genome) -> dict[str, Any]:
        return {"outputs": list(self.outputs), **genotype.to_json()}

    def from_json(self, data: dict[str, Any]) -> Genome:
        return cppn_from_json(data, self.functions, self.outputs)

    def size(self, genotype: Genome) -> int:
        """Node genes plus enabled connection genes."""
        return sum(genotype.size)

    def describe(self, genotype: Genome) -> str:
        return "CPPN: " + describe(genotype, {k: f"f_{o}" for k, o in enumerate(self.outputs)})


class ESHyperNEAT(SearchAlgorithm[Genome]):
    """NEAT's population of CPPNs composed with the evolvable substrate's encoding."""

    Config = ESHyperNEATConfig
    summary = "ES-HyperNEAT: NEAT-evolved CPPNs that also place the hidden neurons"
    places_neurons = True
    default_population: ClassVar[int] = DEFAULT_POP_SIZE
    search: Population
    encoding: ESHyperNEATEncoding

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self._sizes: dict[str, float] = {}

    @classmethod
    def plan(cls, sizes: SubstrateSizes, options: ESHyperNEATConfig, pop_size: int | None) -> Plan:
        """Networks of the inputs, the outputs and up to ``max_hidden`` discovered neurons."""
        return replace(
            super().plan(sizes, options, pop_size), neurons=sizes.n_outputs + options.max_hidden
        )

    @classmethod
    def create(
        cls,
        substrate: Substrate,
        options: ESHyperNEATConfig,
        pop_size: int | None,
        rng: np.random.Generator,
    ) -> ESHyperNEAT:
        spec = cppn_spec(options, 1, int(options.leo))
        encoding = ESHyperNEATEncoding(
            options.search(), spec.functions, options.output_amplitude, options.cppn_bias
        )
        pop = pop_size or cls.default_population
        return cls(Population(spec, options, pop, rng), encoding, options, pop)

    @classmethod
    def fit(cls, substrate: Substrate, options: ESHyperNEATConfig) -> Substrate:
        """The run's substrate: the adapter's inputs and outputs only (ES-HyperNEAT finds its
        own hidden neurons: ViVAE's 3 × 3 layer and ``substrate.hidden`` are left out), updated
        ``options.steps`` times per env step."""
        outputs = substrate.output_indices
        index = np.full(substrate.n_neurons, -1)
        index[outputs] = np.arange(outputs.size)
        groups = []  # the adapter's groups among what is left (the evaluator's probe sizes them)
        for g in substrate.groups:
            keep = index[g.targets] >= 0
            if g.kind == "neuron":
                keep &= index[g.sources] >= 0
            sources = g.sources if g.kind == "bias" else g.sources[keep]
            sources = index[sources] if g.kind == "neuron" else sources
            targets = index[g.targets[keep]]
            groups.append(ConnectionGroup(g.name, g.kind, sources, targets))
        return replace(
            substrate,
            neuron_coords=substrate.neuron_coords[outputs],
            output_indices=np.arange(outputs.size),
            groups=tuple(groups),
            activation_steps=options.steps,
        )

    def _tell(self, genotypes: Sequence[Genome], fitness: np.ndarray) -> None:
        decoded, found = self.encoding.last
        if len(decoded) != len(genotypes) or any(
            a is not b for a, b in zip(decoded, genotypes, strict=True)
        ):  # told about genomes decoded elsewhere: nothing to report of their networks
            found = []
        self._sizes = _sizes(found, fitness)
        super()._tell(genotypes, fitness)

    def metrics(self) -> dict[str, float]:
        """NEAT's (species, CPPN sizes) and the discovered networks': hidden neurons and
        connections of the generation's best and their population means, and how many genomes
        found more than ``max_hidden`` hidden nodes (and express nothing)."""
        return {**super().metrics(), **self._sizes}


def _sizes(found: Sequence[Discovered], fitness: np.ndarray) -> dict[str, float]:
    if not found:
        return dict.fromkeys(SIZE_COLUMNS, float("nan"))
    best = found[int(np.argmax(fitness))]
    hidden = np.array([d.n_hidden for d in found], float)
    connections = np.array([d.n_connections for d in found], float)
    return {
        "hidden_neurons_best": float(best.n_hidden),
        "hidden_neurons_mean": float(hidden.mean()),
        "connections_best": float(best.n_connections),
        "connections_mean": float(connections.mean()),
        "over_cap": float(sum(d.over_cap for d in found)),
    }
