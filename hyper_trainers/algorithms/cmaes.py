"""CMA-ES on the substrate's weights themselves: the direct-encoding baseline.

The genome is one number per connection and bias of the substrate (``DirectEncoding``), searched
with the ``cma`` package. Its standard-normal draws come from our seeded Generator (``cma``'s
``randn`` option), so it never touches numpy's global random state.

Checkpoints: ``cma``'s strategy object holds dozens of internal fields (evolution paths,
eigendecomposition, step-size adaptation state, stopping bookkeeping) and is only meant to be
pickled. Rather than pickling it or copying its private fields, a checkpoint stores the fitness
of every generation told so far and :meth:`CMAES.restore` replays them, ask/tell, into the freshly
built strategy: since every draw comes from the seeded Generator, the replay reproduces the state
bit for bit (the checkpoint's saved mean and sigma are compared to prove it, which also catches a
different ``cma`` version). The cost is one ask/tell per past generation, no evaluations.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import cma
import numpy as np

from hyper_trainers.core.algorithm import Algorithm
from hyper_trainers.core.encodings import DirectEncoding
from hyper_trainers.core.limits import check_memory, count
from hyper_trainers.core.substrate import Substrate, SubstrateSizes

#: float64 matrices of n × n that full CMA-ES keeps (the covariance C, its eigenvectors B and
#: the C = B·D²·Bᵀ product being formed)
COVARIANCE_COPIES = 3


@dataclass(frozen=True)
class CMAESConfig:
    """Options of the ``cmaes`` algorithm.

    Attributes:
        sigma0: initial step size (weights are O(1): 0.5 by default).
        init_mean: every weight's initial mean.
        bound: if set, weights are kept in [-bound, bound].
        diagonal: sample with a diagonal covariance only (sep-CMA-ES; for very large genomes).
    """

    sigma0: float = 0.5
    init_mean: float = 0.0
    bound: float | None = None
    diagonal: bool = False

    def __post_init__(self) -> None:
        if not self.sigma0 > 0:
            raise ValueError(f"sigma0 must be positive, got {self.sigma0}")
        if self.bound is not None and not self.bound > 0:
            raise ValueError(f"bound must be positive, got {self.bound}")


def default_pop_size(n_parameters: int) -> int:
    """CMA-ES's default population 4 + ⌊3 ln n⌋."""
    return 4 + int(3 * np.log(max(n_parameters, 1)))


class CMAES(Algorithm[np.ndarray]):
    """CMA-ES maximising fitness over a flat weight vector."""

    Config = CMAESConfig
    summary = "CMA-ES on the substrate's weights (direct encoding)"

    def __init__(
        self,
        n_parameters: int,
        config: CMAESConfig,
        pop_size: int,
        rng: np.random.Generator,
    ) -> None:
        super().__init__()
        if pop_size < 2:
            raise ValueError(f"cmaes needs a population of at least 2, got {pop_size}")
        self.config = config
        self.pop_size = pop_size
        self.encoding = DirectEncoding()
        self._rng = rng
        self._initial_rng_state = rng.bit_generator.state
        self._history: list[np.ndarray] = []  # fitness told per generation, for exact restore
        options: dict[str, Any] = {
            "popsize": pop_size,
            "randn": lambda *shape: rng.standard_normal(shape),
            "seed": np.nan,  # with our own randn, cma must not seed numpy's global generator
            "verbose": -9,
            "verb_disp": 0,
            "verb_log": 0,
            "CMA_diagonal": bool(config.diagonal),
        }
        if config.bound is not None:
            options["bounds"] = [-config.bound, config.bound]
        if not config.diagonal:
            check_memory(
                f"cmaes on {count(n_parameters)} weights: its covariance matrix",
                COVARIANCE_COPIES * 8.0 * float(n_parameters) ** 2,
                hint="set algorithm.diagonal=true (sep-CMA-ES, linear memory)",
            )
        self._es = cma.CMAEvolutionStrategy(
            np.full(n_parameters, config.init_mean), config.sigma0, options
        )

    @classmethod
    def default_pop_size(cls, sizes: SubstrateSizes, options: Any) -> int:
        """CMA-ES's own default for the substrate's weights."""
        return default_pop_size(sizes.n_parameters)

    @classmethod
    def create(
        cls,
        substrate: Substrate,
        options: CMAESConfig,
        pop_size: int | None,
        rng: np.random.Generator,
    ) -> CMAES:
        n = substrate.n_parameters
        return cls(n, options, pop_size or default_pop_size(n), rng)

    def _ask(self) -> Sequence[np.ndarray]:
        return [np.asarray(x, dtype=np.float64) for x in self._es.ask()]

    def _tell(self, genotypes: Sequence[np.ndarray], fitness: np.ndarray) -> None:
        finite = fitness[np.isfinite(fitness)]
        floor = (finite.min() - 1.0) if finite.size else 0.0
        loss = -np.where(np.isfinite(fitness), fitness, floor)  # cma minimises
        self._es.tell(list(genotypes), loss.tolist())
        self._history.append(np.array(fitness, dtype=np.float64))

    def _checkpoint(self) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
        history = np.array(self._history, dtype=np.float64).reshape(-1, self.pop_size)
        data = {
            "method": "replay",
            "cma_version": cma.__version__,
            "initial_rng": self._initial_rng_state,
            "rng": self._rng.bit_generator.state,
            "countiter": int(self._es.countiter),
        }
        arrays = {
            "fitness_history": history,
            "mean": np.asarray(self._es.mean, dtype=np.float64),
            "sigma": np.array(float(self._es.sigma)),
        }
        return data, arrays

    def _restore(self, data: dict[str, Any], arrays: dict[str, np.ndarray]) -> None:
        if self._history or self._es.countiter:
            raise RuntimeError("restore() needs a freshly built CMAES")
        if self._rng.bit_generator.state != data["initial_rng"]:
            raise ValueError("checkpoint was made with a different seed")
        history = np.asarray(arrays["fitness_history"], dtype=np.float64)
        for fitness in history:
            self._tell(self._ask(), fitness)
        mean, sigma = np.asarray(self._es.mean), float(self._es.sigma)
        if not (np.array_equal(mean, arrays["mean"]) and sigma == float(arrays["sigma"])):
            raise ValueError(
                f"replaying the history did not reproduce the saved CMA-ES state (made with cma "
                f"{data['cma_version']}, this is cma {cma.__version__})"
            )
        if self._rng.bit_generator.state != data["rng"]:
            raise ValueError("replaying the history did not reproduce the saved RNG state")

    def _state(self) -> dict[str, Any]:
        return {
            "mean": np.asarray(self._es.mean).tolist(),
            "sigma": float(self._es.sigma),
            "evaluations": int(self._es.countevals),
        }
