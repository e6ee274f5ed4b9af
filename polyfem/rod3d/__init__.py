"""Three-dimensional geometrically exact (Simo-Reissner) filaments.

Modules, dependencies one way: :mod:`rotations` (quaternions, exp/log) ->
:mod:`reference` (numpy element) and :mod:`kernel` (compiled element) ->
:mod:`rod` (the discretised filament) -> :mod:`statics`, :mod:`brownian`;
:mod:`chain` is the exact-chain oracle (imports nothing of the simulator).
"""
