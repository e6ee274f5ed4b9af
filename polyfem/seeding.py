"""Random streams for independent realizations and sweep points.

Every random number polyfem draws comes from a :class:`numpy.random.SeedSequence`
derived from one *root seed* (an integer in [0, 2**128), stored with the
results).  The derivation is a pure function of (root seed, sweep point,
realization index), so a realization is reproduced bitwise wherever and in
whichever order it runs: serially, in worker processes or on a dask cluster.

Layout of the streams (``spawn_key`` of the :class:`~numpy.random.SeedSequence`):

==============================  ==========================  ====================
stream                          spawn_key                   obtained from
==============================  ==========================  ====================
realization i (no sweep)        ``(i,)``                    ``realization_seeds(root, n)[i]``
sweep point k                   ``(SWEEP_DOMAIN, k)``       ``point_seed(root, k)``
realization i of point k        ``(SWEEP_DOMAIN, k, i)``    ``realization_seeds(point_seed(root, k), n)[i]``
==============================  ==========================  ====================

``realization_seeds(root, n)`` equals ``SeedSequence(root).spawn(n)``, but
child ``i`` is built directly as ``SeedSequence(root, spawn_key=(i,))``: it
does not depend on ``n`` (prefix stability, so an ensemble can be extended)
nor on how many children were spawned from a parent object before.  Sweep
points live under the tag ``SWEEP_DOMAIN`` so that no sweep stream coincides
with a realization stream of a plain run with the same root seed.
"""
from __future__ import annotations

from numbers import Integral

import numpy as np

from polyfem.errors import ParameterError, check_integer

__all__ = [
    "MAX_SEED",
    "child_seed",
    "SWEEP_DOMAIN",
    "check_seed",
    "as_seed_sequence",
    "realization_seed",
    "realization_seeds",
    "point_seed",
    "same_stream",
]

#: Largest admissible root seed (seeds are integers in [0, 2**128)).
MAX_SEED = 2**128 - 1
#: First spawn_key word of sweep-point streams ("SWEEP" in ASCII).
SWEEP_DOMAIN = 0x5357454550
#: Largest realization or sweep-point index.
_MAX_INDEX = 2**63 - 1


def check_seed(seed, name: str = "seed") -> int:
    """Return ``seed`` as int after checking it is an integer in [0, 2**128).

    >>> check_seed(12345)
    12345
    >>> check_seed(-1)
    Traceback (most recent call last):
    ...
    polyfem.errors.ParameterError: seed must be an integer in [0, 340282366920938463463374607431768211455]; got -1
    """  # noqa: E501 - the doctest's expected message is one line
    return check_integer(name, seed, low=0, high=MAX_SEED)


def as_seed_sequence(seed, name: str = "seed") -> np.random.SeedSequence:
    """A root seed (int) or an existing :class:`~numpy.random.SeedSequence`, as a SeedSequence.

    An integer is checked with :func:`check_seed`; a SeedSequence (e.g. from
    :func:`point_seed`) is returned unchanged.
    """
    if isinstance(seed, np.random.SeedSequence):
        return seed
    if isinstance(seed, Integral) and not isinstance(seed, bool):
        return np.random.SeedSequence(check_seed(seed, name))
    raise ParameterError(
        f"{name} must be an integer in [0, 2**128) or a numpy.random.SeedSequence; "
        f"got {seed!r}")


def child_seed(parent: np.random.SeedSequence, index: int) -> np.random.SeedSequence:
    """What ``parent.spawn()`` would return as child number ``index`` of a fresh parent,
    independent of the parent's ``n_children_spawned`` counter."""
    return np.random.SeedSequence(parent.entropy,
                                  spawn_key=tuple(parent.spawn_key) + (index,),
                                  pool_size=parent.pool_size)


def realization_seed(root_seed, index: int) -> np.random.SeedSequence:
    """The stream of realization ``index``: ``realization_seeds(root_seed, index + 1)[index]``.

    Parameters
    ----------
    root_seed : int or numpy.random.SeedSequence
        Root seed in [0, 2**128), or a point stream from :func:`point_seed`.
    index : int
        Realization index, >= 0.

    Examples
    --------
    >>> realization_seed(7, 3).spawn_key
    (3,)
    """
    parent = as_seed_sequence(root_seed, "root_seed")
    index = check_integer("index", index, low=0, high=_MAX_INDEX)
    return child_seed(parent, index)


def realization_seeds(root_seed, n: int) -> list[np.random.SeedSequence]:
    """Streams of realizations 0..n-1, equal to ``SeedSequence(root_seed).spawn(n)``.

    Child ``i`` is the same for every ``n > i`` (prefix stable).

    Parameters
    ----------
    root_seed : int or numpy.random.SeedSequence
        Root seed in [0, 2**128), or a point stream from :func:`point_seed`
        (its realizations are then children of that point).
    n : int
        Number of realizations, >= 0.

    Returns
    -------
    list of numpy.random.SeedSequence
        Pass one to :func:`numpy.random.default_rng` to get a generator.

    Examples
    --------
    >>> a = realization_seeds(2024, 3)
    >>> b = realization_seeds(2024, 10)
    >>> [s.spawn_key for s in a]
    [(0,), (1,), (2,)]
    >>> all(same_stream(x, y) for x, y in zip(a, b))
    True
    """
    parent = as_seed_sequence(root_seed, "root_seed")
    n = check_integer("n", n, low=0, high=_MAX_INDEX)
    return [child_seed(parent, i) for i in range(n)]


def point_seed(root_seed, point_index: int) -> np.random.SeedSequence:
    """The stream of sweep point ``point_index`` (a parameter combination).

    Each point has its own independent family of realization streams,
    ``realization_seeds(point_seed(root, k), n)``; none of them coincides
    with a stream of a plain (non-sweep) run with the same root seed.

    Parameters
    ----------
    root_seed : int
        Root seed in [0, 2**128).
    point_index : int
        Index of the point in the sweep, >= 0.

    Examples
    --------
    >>> point_seed(7, 2).spawn_key == (SWEEP_DOMAIN, 2)
    True
    >>> realization_seed(point_seed(7, 2), 5).spawn_key == (SWEEP_DOMAIN, 2, 5)
    True
    """
    root = np.random.SeedSequence(check_seed(root_seed, "root_seed"))
    point_index = check_integer("point_index", point_index, low=0, high=_MAX_INDEX)
    return np.random.SeedSequence(root.entropy, spawn_key=(SWEEP_DOMAIN, point_index),
                                  pool_size=root.pool_size)


def same_stream(a: np.random.SeedSequence, b: np.random.SeedSequence) -> bool:
    """True if two SeedSequences produce the same random stream.

    Compares entropy, spawn key and pool size (not the spawn counter).

    >>> same_stream(realization_seed(1, 0), np.random.SeedSequence(1).spawn(1)[0])
    True
    >>> same_stream(realization_seed(1, 0), realization_seed(2, 0))
    False
    """
    return (_entropy_key(a.entropy) == _entropy_key(b.entropy)
            and tuple(a.spawn_key) == tuple(b.spawn_key) and a.pool_size == b.pool_size)


def _entropy_key(entropy):
    # entropy is an int, or a sequence of ints when built from a list
    if isinstance(entropy, Integral):
        return (int(entropy),)
    return tuple(int(x) for x in np.ravel(entropy))
