"""A NEAT population: the genomes to evaluate next and everything reproduction needs.

:meth:`Population.advance` takes the current genomes' fitness and breeds the next generation:
speciate → update stagnation → allocate offspring by shared fitness → reproduce. The algorithms
(``neat``, ``hyperneat``, ``eshyperneat``) compose it, a
:class:`~hyper_trainers.core.algorithm.Search`, with their own encodings.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from hyper_trainers.neat.config import NEATConfig
from hyper_trainers.neat.distance import Coefficients
from hyper_trainers.neat.genome import Genome, pack, unpack
from hyper_trainers.neat.innovation import InnovationTracker
from hyper_trainers.neat.operators import GenomeSpec, initial_population
from hyper_trainers.neat.reproduction import reproduce
from hyper_trainers.neat.species import (
    Species,
    offspring_counts,
    speciate,
    update_stagnation,
)


def next_threshold(threshold: float, species: int, config: NEATConfig) -> float:
    """δ_t for the next generation: unchanged when fixed, else one ``threshold_step`` towards
    ``target_species`` species (never below ``min_threshold``)."""
    target = config.target_species
    if target is None or species == target:
        return threshold
    step = config.threshold_step if species > target else -config.threshold_step
    return max(config.min_threshold, threshold + step)


class Population:
    """Args:
    spec: the genomes' inputs, outputs and activation table.
    config: NEAT's options.
    size: genomes per generation.
    rng: every draw (initial weights, mutations, crossover, parents).
    """

    def __init__(
        self, spec: GenomeSpec, config: NEATConfig, size: int, rng: np.random.Generator
    ) -> None:
        if size < 2:
            raise ValueError(f"NEAT needs a population of at least 2, got {size}")
        self.spec, self.config, self.size, self.rng = spec, config, size, rng
        self.coefficients = Coefficients.from_config(config)
        self.tracker = InnovationTracker(spec.first_free_key, spec.n_initial_links)
        self.genomes: list[Genome] = initial_population(spec, config, size, rng)
        self.species: list[Species] = []
        self.next_species_key = 0
        #: δ_t of the next speciation: the config's, then moved by a dynamic threshold
        self.threshold = float(config.compatibility_threshold)
        self.speciated_at = self.threshold  # δ_t of the last speciation, for the metrics
        self.generation = 0
        self.evaluated: list[Genome] = []  # the last evaluated generation …
        self.fitness = np.zeros(0)  # … and its fitness

    def ask(self) -> list[Genome]:
        """The genomes to evaluate next."""
        return list(self.genomes)

    def tell(self, genotypes: Sequence[Genome], fitness: np.ndarray) -> None:
        """The fitness of :meth:`ask`'s genomes: breed the next generation."""
        self.advance(fitness)

    def state(self) -> dict[str, Any]:
        """The species, for ``state.json``."""
        return {"species": [s.to_json() for s in self.species]}

    def advance(self, fitness: np.ndarray) -> None:
        """Breed the next generation from the current genomes' fitness."""
        fitness = np.asarray(fitness, np.float64)
        self.species, self.next_species_key = speciate(
            self.genomes,
            self.species,
            self.coefficients,
            self.threshold,
            self.generation,
            self.next_species_key,
        )
        self.speciated_at = self.threshold
        self.threshold = next_threshold(self.threshold, len(self.species), self.config)
        update_stagnation(self.species, fitness, self.generation)
        counts = offspring_counts(
            self.species, fitness, self.size, self.generation, self.config.stagnation_limit
        )
        self.evaluated = self.genomes
        self.fitness = fitness
        self.genomes = reproduce(
            self.genomes,
            fitness,
            self.species,
            counts,
            self.spec,
            self.config,
            self.tracker,
            self.rng,
        )
        self.species = [s for s, n in zip(self.species, counts.tolist(), strict=True) if n > 0]
        self.generation += 1

    def metrics(self) -> dict[str, float]:
        """Species and genome sizes of the last evaluated generation (and, with a dynamic
        threshold, the δ_t it was speciated at)."""
        evaluated = self.evaluated or self.genomes
        nodes = np.array([g.n_nodes for g in evaluated], float)
        links = np.array([int(g.enabled.sum()) for g in evaluated], float)
        best = int(np.argmax(self.fitness)) if self.fitness.size else 0
        dynamic = {}
        if self.config.target_species is not None:
            dynamic["compatibility_threshold"] = float(
                getattr(self, "speciated_at", self.threshold)
            )
        return {
            **dynamic,
            "species": float(len(self.species)),
            "genome_nodes_mean": float(nodes.mean()),
            "genome_connections_mean": float(links.mean()),
            "genome_nodes_best": float(nodes[best]),
            "genome_connections_best": float(links[best]),
        }

    def checkpoint(self) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
        """JSON-able state and named arrays from which :meth:`restore` continues exactly."""
        arrays = pack(self.genomes, "genome_")
        if self.species:
            arrays |= pack([s.representative for s in self.species], "representative_")
        arrays["fitness"] = self.fitness.copy()
        data = {
            "generation": self.generation,
            "next_species_key": self.next_species_key,
            "threshold": self.threshold,
            "species": [s.to_json() for s in self.species],
            "tracker": self.tracker.state(),
            "rng": self.rng.bit_generator.state,
        }
        return data, arrays

    def restore(self, data: dict[str, Any], arrays: dict[str, np.ndarray]) -> None:
        functions = self.spec.functions
        self.genomes = unpack(arrays, "genome_", functions)
        reps = unpack(arrays, "representative_", functions) if data["species"] else []
        self.species = [
            Species(
                int(s["key"]),
                rep,
                int(s["created"]),
                [int(m) for m in s["members"]],
                float(s["best_fitness"]),
                int(s["last_improved"]),
            )
            for s, rep in zip(data["species"], reps, strict=True)
        ]
        self.fitness = np.asarray(arrays["fitness"], np.float64).copy()
        self.generation = int(data["generation"])
        self.next_species_key = int(data["next_species_key"])
        # checkpoints from before the dynamic threshold hold none: theirs was the config's
        self.threshold = float(data.get("threshold", self.config.compatibility_threshold))
        self.tracker = InnovationTracker.from_state(data["tracker"])
        self.rng.bit_generator.state = data["rng"]
