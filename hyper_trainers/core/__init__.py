"""The training loop every algorithm shares, on any Gymnasium env.

Substrate and layouts (where neurons sit), weight mapping and encodings (genotype → network
parameters), the batched recurrent network, the substrate adapter and env helpers (Gymnasium
spaces ↔ substrate), rollouts and evaluators, the algorithm protocol, the Trainer and its
callbacks, and the typed-config helpers. Nothing here imports another subpackage of
``hyper_trainers``, nor ``vivae_gym`` other than through Gymnasium's registry.
"""
