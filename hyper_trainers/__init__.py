"""Neuroevolution trainers with indirect encodings (HyperNEAT, HyperGP) for any Gymnasium env.

The pieces, in the order data flows through them: a :class:`Substrate` (where inputs and neurons
sit, which connections exist), an algorithm's genotypes decoded onto it into
:class:`NetworkParams`, a batched recurrent network run by an evaluator in vector envs through a
:class:`SubstrateAdapter`, and the :class:`Trainer` loop. See ``docs/trainers.md``.
"""

__version__ = "0.1.0"

from hyper_trainers.adapter import SubstrateAdapter, UnsupportedSpaceError  # noqa: E402
from hyper_trainers.algorithms import ALGORITHMS, Algorithm, AlgorithmBase  # noqa: E402
from hyper_trainers.encodings import DirectEncoding, decode_weight_functions  # noqa: E402
from hyper_trainers.evaluators import EVALUATORS, EvaluatorOptions, make_evaluator  # noqa: E402
from hyper_trainers.network import BatchedNetwork, NetworkParams  # noqa: E402
from hyper_trainers.rollout import Evaluation, RolloutSpec  # noqa: E402
from hyper_trainers.substrate import ConnectionGroup, Substrate, vivae_substrate  # noqa: E402
from hyper_trainers.trainer import Budget, Trainer  # noqa: E402
from hyper_trainers.weight_mapping import WeightMapping  # noqa: E402

__all__ = [
    "ALGORITHMS",
    "EVALUATORS",
    "Algorithm",
    "AlgorithmBase",
    "BatchedNetwork",
    "Budget",
    "ConnectionGroup",
    "DirectEncoding",
    "Evaluation",
    "EvaluatorOptions",
    "NetworkParams",
    "RolloutSpec",
    "Substrate",
    "SubstrateAdapter",
    "Trainer",
    "UnsupportedSpaceError",
    "WeightMapping",
    "__version__",
    "decode_weight_functions",
    "make_evaluator",
    "vivae_substrate",
]
