"""Random streams: reproducible, prefix stable, independent per realization and sweep point."""
import numpy as np
import pytest

from polyfem.errors import ParameterError
from polyfem.seeding import (
    MAX_SEED,
    SWEEP_DOMAIN,
    as_seed_sequence,
    check_seed,
    point_seed,
    realization_seed,
    realization_seeds,
    same_stream,
)


def _draws(seed_sequence, n=8):
    return np.random.default_rng(seed_sequence).random(n)


def test_realization_seeds_equal_numpy_spawn_of_the_root():
    ours = realization_seeds(123, 5)
    numpys = np.random.SeedSequence(123).spawn(5)
    for a, b in zip(ours, numpys):
        assert same_stream(a, b)
        assert np.array_equal(_draws(a), _draws(b))


def test_realization_seeds_are_prefix_stable_whatever_n():
    short = realization_seeds(99, 3)
    long = realization_seeds(99, 50)
    for i, s in enumerate(short):
        assert np.array_equal(_draws(s), _draws(long[i]))
        assert np.array_equal(_draws(s), _draws(realization_seed(99, i)))


def test_children_of_a_used_parent_object_do_not_depend_on_its_spawn_counter():
    parent = np.random.SeedSequence(5)
    parent.spawn(7)  # a parent that has already spawned children
    assert same_stream(realization_seeds(parent, 2)[1], realization_seed(5, 1))


def test_realization_streams_differ_between_indices_and_roots():
    draws = [_draws(s, 4) for s in realization_seeds(1, 20)]
    draws.append(_draws(realization_seed(2, 0), 4))
    assert len({d.tobytes() for d in draws}) == len(draws)


def test_point_streams_are_distinct_from_plain_run_streams():
    plain = {_draws(s, 4).tobytes() for s in realization_seeds(7, 10)}
    for k in range(3):
        p = point_seed(7, k)
        assert p.spawn_key == (SWEEP_DOMAIN, k)
        assert _draws(p, 4).tobytes() not in plain
        for s in realization_seeds(p, 10):
            assert _draws(s, 4).tobytes() not in plain
    # and different points give different families
    assert not np.array_equal(_draws(realization_seed(point_seed(7, 0), 0)),
                              _draws(realization_seed(point_seed(7, 1), 0)))


def test_point_seed_is_reproducible():
    assert same_stream(point_seed(11, 4), point_seed(11, 4))
    assert np.array_equal(_draws(realization_seed(point_seed(11, 4), 3)),
                          _draws(realization_seed(point_seed(11, 4), 3)))


@pytest.mark.parametrize("bad", [-1, MAX_SEED + 1, 1.5, "12", None, True])
def test_bad_seeds_are_refused_naming_the_range(bad):
    with pytest.raises(ParameterError, match="seed must be an integer"):
        realization_seeds(bad, 2)
    with pytest.raises(ParameterError, match="seed"):
        point_seed(bad, 0)


def test_largest_seed_and_numpy_integers_are_accepted():
    assert check_seed(MAX_SEED) == MAX_SEED
    assert check_seed(np.int64(3)) == 3
    assert same_stream(as_seed_sequence(np.uint32(3)), np.random.SeedSequence(3))


def test_bad_counts_and_indices_are_refused():
    with pytest.raises(ParameterError, match="n must be an integer"):
        realization_seeds(1, -1)
    with pytest.raises(ParameterError, match="point_index must be an integer"):
        point_seed(1, -2)
    with pytest.raises(ParameterError, match="index must be an integer"):
        realization_seed(1, 2.0)
    assert realization_seeds(1, 0) == []


@pytest.mark.parametrize("steps,width", [(3, 7), (5000, 64)])
def test_the_noise_draw_is_bitwise_numpys_and_leaves_the_generator_where_numpy_does(steps, width):
    """Small blocks are drawn by numpy, large ones in compiled code; both must give the
    numbers (and the generator state afterwards) of generator.standard_normal(out=...), so
    that a realization's stream does not depend on the block size."""
    from types import SimpleNamespace

    from polyfem.dynamics.noise import COMPILED_DRAW_MINIMUM, NoiseLayout

    assert (steps * width >= COMPILED_DRAW_MINIMUM) == (steps == 5000)
    layout = NoiseLayout(width - 1, 0, 0, 1)
    mine = [SimpleNamespace(generator=np.random.default_rng(np.random.SeedSequence([4, i])))
            for i in range(3)]
    numpys = [np.random.default_rng(np.random.SeedSequence([4, i])) for i in range(3)]
    got = layout.draw(mine, steps)
    for i, g in enumerate(numpys):
        expected = np.empty((steps, width))
        g.standard_normal(out=expected)
        assert np.array_equal(got[i], expected)
        assert mine[i].generator.standard_normal() == g.standard_normal()
