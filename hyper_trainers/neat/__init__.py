"""NEAT, our own: genes and genomes, the compatibility distance, species, reproduction and the
population, and CPPNs; the ``neat`` and ``hyperneat`` algorithms wrap it (``docs/hyperneat.md``).
"""
