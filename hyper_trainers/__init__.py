"""Neuroevolution trainers with indirect encodings (HyperNEAT, HyperGP) for any Gymnasium env.

The pieces, in the order data flows through them: a :class:`Substrate` (where inputs and neurons
sit, which connections exist), an algorithm's genotypes decoded onto it into
:class:`NetworkParams`, a batched recurrent network run by an evaluator in vector envs through a
:class:`SubstrateAdapter`, and the :class:`Trainer` loop. See ``docs/trainers.md``;
``docs/architecture.md`` maps the subpackages (``core``, ``neat``, ``gp``, ``algorithms``,
``runs``, ``evolution``, ``baselines``, ``training``, ``study``, ``cli``) and the direction of
their imports.

One experiment, as the CLI and the study run it: :func:`train` (a config → a run folder and its
:class:`RunResult`) and :func:`resume`; see ``docs/python_api.md``.
"""

from hyper_trainers.algorithms import ALGORITHMS
from hyper_trainers.core.adapter import SubstrateAdapter, UnsupportedSpaceError
from hyper_trainers.core.algorithm import Algorithm, Plan, SearchAlgorithm
from hyper_trainers.core.encodings import DirectEncoding, decode_weight_functions
from hyper_trainers.core.evaluators import EVALUATORS, make_evaluator
from hyper_trainers.core.evaluators.base import EvaluatorOptions
from hyper_trainers.core.network import BatchedNetwork, NetworkParams
from hyper_trainers.core.rollout import Evaluation, RolloutSpec
from hyper_trainers.core.substrate import ConnectionGroup, Substrate, vivae_substrate
from hyper_trainers.core.trainer import Budget, Trainer
from hyper_trainers.core.weight_mapping import WeightMapping
from hyper_trainers.evolution.config import TrainConfig
from hyper_trainers.runs.kind import RunResult
from hyper_trainers.training import (
    LoadedPolicy,
    check,
    load_policy,
    open_resumed,
    open_run,
    resume,
    train,
)
from hyper_trainers.version import __version__

__all__ = [
    "ALGORITHMS",
    "EVALUATORS",
    "Algorithm",
    "BatchedNetwork",
    "Budget",
    "ConnectionGroup",
    "DirectEncoding",
    "Evaluation",
    "LoadedPolicy",
    "EvaluatorOptions",
    "NetworkParams",
    "Plan",
    "RolloutSpec",
    "RunResult",
    "SearchAlgorithm",
    "Substrate",
    "SubstrateAdapter",
    "TrainConfig",
    "Trainer",
    "UnsupportedSpaceError",
    "WeightMapping",
    "__version__",
    "check",
    "decode_weight_functions",
    "load_policy",
    "make_evaluator",
    "open_resumed",
    "open_run",
    "resume",
    "train",
    "vivae_substrate",
]
