"""NEAT's options: one frozen dataclass, defaults from Stanley & Miikkulainen (2002).

``NEATConfig`` holds what direct NEAT (``--algo neat``) uses; HyperNEAT's options
(:class:`~hyper_trainers.algorithms.hyperneat.HyperNEATConfig`) are the same fields with the
paper's Table 1 as defaults. Sources of every default are in ``docs/hyperneat.md``.
"""

from __future__ import annotations

from dataclasses import dataclass


def _probability(name: str, value: float) -> None:
    if not 0.0 <= value <= 1.0:
        raise ValueError(f"{name} must lie in [0, 1], got {value}")


@dataclass(frozen=True)
class NEATConfig:
    """NEAT's options (direct NEAT defaults: Stanley & Miikkulainen 2002, §4.1).

    Attributes:
        compatibility_threshold: δ_t, the distance below which a genome joins a species (the
            starting value when ``target_species`` is set).
        target_species: None keeps δ_t fixed; a number makes it dynamic, as in Stanley's NEAT
            and rtNEAT, SharpNEAT and MultiNEAT: after each speciation δ_t moves by
            ``threshold_step`` towards this many species (up with more, down with fewer).
        threshold_step: how far a dynamic δ_t moves per generation.
        min_threshold: the floor of a dynamic δ_t (it never reaches 0, where every genome
            would found its own species).
        excess_coefficient: C1, weight of excess genes.
        disjoint_coefficient: C2, weight of disjoint genes.
        weight_coefficient: C3, weight of the mean weight difference of matching genes.
        activation_coefficient: C_ACT, weight of matching genes whose output nodes' activation
            functions differ (the paper's HyperNEAT term; 0 for homogeneous NEAT).
        normalize_below: E and D are divided by N, the larger genome's gene count, unless both
            genomes have fewer genes than this (then N = 1; Stanley's "fewer than 20 genes").
        mating_probability: chance a child is made by crossover (then also mutated); otherwise by
            mutation alone.
        interspecies_mating: chance a crossover's second parent comes from another species.
        add_node_probability: chance a child gets an add-node mutation.
        add_link_probability: chance a child gets an add-link mutation (if it got no new node).
        weight_mutation_probability: chance a child without a structural mutation has its weights
            mutated; then each weight is perturbed, or with ``weight_replace_probability``
            replaced.
        weight_replace_probability: per weight, chance of a fresh value instead of a perturbation.
        weight_perturb_power: perturbations are uniform in ±power.
        weight_amplitude: weights are drawn uniform in ±amplitude and clamped to it.
        toggle_enable_probability: per child, chance one connection gene flips enabled/disabled.
        disabled_inherit_probability: chance an inherited gene is disabled when it is disabled in
            either parent.
        activation_mutation_probability: per child, chance one hidden node gets a new activation.
        survival_threshold: the fraction of each species (at least one) that may parent.
        elitism: fraction of each species (rounded up: at least its champion) copied unchanged.
        stagnation_limit: generations without improvement of a species' best fitness after which
            it gets no offspring (the species holding the population's best is spared).
        add_link_tries: attempts to find an unconnected, admissible node pair.
        feed_forward: forbid links that close a cycle (CPPNs always are; direct NEAT may recur).
    """

    compatibility_threshold: float = 3.0
    target_species: int | None = None
    threshold_step: float = 0.3
    min_threshold: float = 0.3
    excess_coefficient: float = 1.0
    disjoint_coefficient: float = 1.0
    weight_coefficient: float = 0.4
    activation_coefficient: float = 0.0
    normalize_below: int = 20
    mating_probability: float = 0.75
    interspecies_mating: float = 0.001
    add_node_probability: float = 0.03
    add_link_probability: float = 0.05
    weight_mutation_probability: float = 0.8
    weight_replace_probability: float = 0.1
    weight_perturb_power: float = 0.5
    weight_amplitude: float = 3.0
    toggle_enable_probability: float = 0.01
    disabled_inherit_probability: float = 0.75
    activation_mutation_probability: float = 0.0
    survival_threshold: float = 0.2
    elitism: float = 0.05
    stagnation_limit: int = 15
    add_link_tries: int = 20
    feed_forward: bool = False

    def __post_init__(self) -> None:
        for name in (
            "mating_probability",
            "interspecies_mating",
            "add_node_probability",
            "add_link_probability",
            "weight_mutation_probability",
            "weight_replace_probability",
            "toggle_enable_probability",
            "disabled_inherit_probability",
            "activation_mutation_probability",
            "elitism",
        ):
            _probability(name, getattr(self, name))
        if not 0.0 < self.survival_threshold <= 1.0:
            raise ValueError(
                f"survival_threshold must lie in (0, 1], got {self.survival_threshold}"
            )
        for name in (
            "compatibility_threshold",
            "excess_coefficient",
            "disjoint_coefficient",
            "weight_coefficient",
            "activation_coefficient",
            "weight_perturb_power",
        ):
            if getattr(self, name) < 0:
                raise ValueError(f"{name} must not be negative, got {getattr(self, name)}")
        if self.target_species is not None and (
            isinstance(self.target_species, bool)
            or not isinstance(self.target_species, int)
            or self.target_species < 1
        ):
            raise ValueError(
                f"target_species must be None or an integer >= 1, got {self.target_species!r}"
            )
        for name in ("threshold_step", "min_threshold"):
            if not 0.0 < getattr(self, name) < float("inf"):
                raise ValueError(f"{name} must be a positive number, got {getattr(self, name)}")
        if not self.weight_amplitude > 0:
            raise ValueError(f"weight_amplitude must be positive, got {self.weight_amplitude}")
        if self.stagnation_limit < 1:
            raise ValueError(f"stagnation_limit must be at least 1, got {self.stagnation_limit}")
        if self.add_link_tries < 1:
            raise ValueError(f"add_link_tries must be at least 1, got {self.add_link_tries}")
        if self.normalize_below < 0:
            raise ValueError(f"normalize_below must not be negative, got {self.normalize_below}")
