"""The package version and name, in a module of their own so that every layer can read them
without importing the package root (which re-exports the whole public API)."""

__version__ = "0.1.0"
#: the distribution's name; run folders, checkpoints and studies record it to say whose they are
PACKAGE = "vivae-hyper"
