"""Neuroevolution trainers with indirect encodings (HyperNEAT, HyperGP) for any Gymnasium env."""

__version__ = "0.1.0"
