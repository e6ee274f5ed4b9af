"""Shared fixtures: the seed paper's microtubule (THEORY.md section 5)."""
import pytest

from polyfem import units
from polyfem.material import make_material
from polyfem.section import HollowCircle

E_MT = units.MICROTUBULE_YOUNG_MODULUS
KT = units.KBT_PAPER
#: scene tables of an actin-like filament (the section of a 7 nm thick rod, lp = 17 um)
ACTIN_TOML = """[section]
shape = "circle"
outer_radius = 0.0035
[material]
model = "isotropic"
persistence_length = 17.0
"""


@pytest.fixture
def tube():
    return HollowCircle(outer_radius=units.MICROTUBULE_OUTER_RADIUS,
                        inner_radius=units.MICROTUBULE_INNER_RADIUS)


def hinged_microtubule_section_filament(length, length_over_lp, elements):
    """A hinged filament of the microtubule section whose E gives L/lp = length_over_lp
    (lp = EI/kT at KT; um, pN)."""
    from polyfem.beam import Filament

    section = HollowCircle()
    mat = make_material("isotropic", E=(length / length_over_lp) * KT / section.second_moment,
                        nu=0.3)
    return Filament(length, elements, mat, section=section, boundary="hinged")


def check_against(estimate, exact, power):
    """Assert the estimate's relative SE is at most ``power`` and its value lies within 4 SE
    of ``exact`` = (value, SE) (both SEs in quadrature)."""
    import numpy as np

    value, se = estimate.value, estimate.standard_error
    ref, ref_se = exact
    assert se / ref <= power, (se / ref, power)
    assert abs(value - ref) < 4 * np.hypot(se, ref_se), (value, se, ref, ref_se)


def microtubule_material(chi=None):
    """Isotropic MT (chi None) or transversely isotropic with E1/G12 = 10^chi."""
    if chi is None:
        return make_material("isotropic", E=E_MT, nu=0.3)
    return make_material("transversely-isotropic", E1=E_MT, nu=0.3, chi=chi)


def pytest_addoption(parser):
    parser.addoption("--long", action="store_true", default=False,
                     help="also run the tests marked long (statistical runs of several minutes "
                          "each, outside the default suite; run them before a release)")


def pytest_collection_modifyitems(config, items):
    if config.getoption("--long"):
        return
    skip = pytest.mark.skip(reason="long statistical run: use pytest --long")
    for item in items:
        if "long" in item.keywords:
            item.add_marker(skip)


def refused_line(path, out, capsys) -> str:
    """The one line with which `polyfem run` and `polyfem check` both refuse the scene file
    ``path`` (exit status 2, the same line), `run` leaving no results file ``out``."""
    from pathlib import Path

    from polyfem.cli import main

    lines = []
    for command in (["run", str(path), "-o", str(out), "--no-progress"], ["check", str(path)]):
        capsys.readouterr()
        assert main(command) == 2
        lines.append(capsys.readouterr().err.strip().splitlines()[-1])
    assert lines[0] == lines[1] and not Path(out).exists(), lines
    return lines[0]
