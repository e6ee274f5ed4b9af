"""The inlined PCG64 stream and ziggurat (polyfem.kernels.pcg64) against numpy itself: the
same 64-bit outputs, the same normals bitwise (the tail beyond the ziggurat's base layer
included) and the same generator state afterwards, so a seed gives the numbers it gave."""
import numpy as np
import pytest

from polyfem.dynamics.noise import COMPILED_DRAW_MINIMUM, NoiseLayout
from polyfem.kernels import pcg64


def test_widening_multiply_is_the_exact_high_half():
    rng = np.random.default_rng(0)
    words = rng.integers(0, 2 ** 63, size=(2000, 2), dtype=np.uint64) * np.uint64(2) \
        + rng.integers(0, 2, size=(2000, 2), dtype=np.uint64)
    words[:4] = [[2 ** 64 - 1, 2 ** 64 - 1], [0, 2 ** 64 - 1], [1, 1], [2 ** 32, 2 ** 32]]
    for a, b in words:
        exact = (int(a) * int(b)) >> 64
        assert int(pcg64.mulhi(a, b)) == exact == int(pcg64.mulhi_reference(a, b))


def test_outputs_are_numpys_random_raw():
    st = pcg64.take_state(np.random.default_rng(np.random.SeedSequence([3, 1])))
    raw = np.random.default_rng(np.random.SeedSequence([3, 1])).bit_generator.random_raw(1000)
    assert [int(pcg64.next_uint64(st)) for _ in range(1000)] == [int(r) for r in raw]


@pytest.mark.parametrize("seed", [0, 7, 2 ** 40 + 3])
def test_normals_and_state_are_numpys_bitwise(seed):
    ours = np.random.default_rng(seed)
    ours.random()  # a cached 32-bit half would be kept: start from a used generator
    theirs = np.random.default_rng(seed)
    theirs.random()
    a = np.empty((2000, 500))
    b = np.empty((2000, 500))
    pcg64.fill_standard_normals_pcg64(ours, a)
    theirs.standard_normal(out=b)
    assert np.array_equal(a, b)
    assert np.abs(a).max() > 3.6541528853610088  # the tail draws (base layer) were exercised
    assert ours.bit_generator.state == theirs.bit_generator.state
    assert ours.standard_normal() == theirs.standard_normal()


class _Realization:
    def __init__(self, generator):
        self.generator = generator


@pytest.mark.parametrize("bit_generator", [np.random.PCG64, np.random.Philox])
def test_noise_draw_is_numpys_for_any_bit_generator(bit_generator):
    steps = COMPILED_DRAW_MINIMUM // 10 + 1
    layout = NoiseLayout(10, 0, 0, 0)
    ours = [_Realization(np.random.Generator(bit_generator(s))) for s in (1, 2)]
    theirs = [np.random.Generator(bit_generator(s)) for s in (1, 2)]
    noise = layout.draw(ours, steps)
    for i, g in enumerate(theirs):
        assert np.array_equal(noise[i], g.standard_normal((steps, 10)))
        assert ours[i].generator.random() == g.random()  # the same state afterwards
