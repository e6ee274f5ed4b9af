"""polyfem: finite-element Brownian dynamics of single semiflexible polymers.

Units throughout: um, s, pN (energies in pN um); see :mod:`polyfem.units`.
"""
__version__ = "0.1.0"
