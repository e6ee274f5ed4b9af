"""Material plugins and cross-sections (issue 2): discovery through the
``polyfem.materials`` entry-point group, validation, the nonlinear example plugin."""
import math
import sys
import textwrap

import numpy as np
import pytest

from polyfem.errors import ParameterError
from polyfem.material import (
    ENTRY_POINT_GROUP,
    available_materials,
    failed_materials,
    get_material,
    make_material,
    refresh_registry,
)
from polyfem.section import HollowCircle, SolidCircle, cowper_hollow_circle, make_section


def test_microtubule_section_properties_match_the_paper():
    """THEORY.md section 5: I = 1.66897e-8 um^4, A = 3.14159e-4 um^2; section 4:
    Cowper k_s = 0.58238 (tube, nu = 0.3), 0.5306 thin-wall limit, 0.8864 solid."""
    s = HollowCircle(0.0125, 0.0075)
    assert s.second_moment == pytest.approx(1.66897e-8, rel=1e-5)
    assert s.area == pytest.approx(3.14159e-4, rel=1e-5)
    assert s.diameter == pytest.approx(0.025)
    assert s.shear_correction_factor(0.3) == pytest.approx(0.58238, abs=1e-5)
    assert cowper_hollow_circle(0.3, 0.99999, 1.0) == pytest.approx(0.5306, abs=1e-4)
    assert SolidCircle(0.01).shear_correction_factor(0.3) == pytest.approx(0.8864, abs=1e-4)
    assert HollowCircle(shear_coefficient=0.53).shear_correction_factor(0.3) == 0.53
    with pytest.raises(ParameterError, match="section.inner_radius"):
        HollowCircle(0.01, 0.02)
    with pytest.raises(ParameterError, match="section.shape must be one of 'hollow-circle', 'circle'"):
        make_section("square")


def test_builtin_materials_are_discovered_through_the_entry_point_group():
    mats = available_materials()
    for name in ["isotropic", "transversely-isotropic", "shear-softening"]:
        assert name in mats
        assert mats[name].__module__.startswith("polyfem_materials.")
    iso = make_material("isotropic", E=1.3e9, nu=0.3)
    assert iso.shear_modulus == pytest.approx(1.3e9 / 2.6)
    ti = make_material("transversely-isotropic", E1=1.3e9, chi=6)
    assert ti.shear_modulus == pytest.approx(1.3e3)
    assert make_material("transversely-isotropic", E1=1.3e9, G12=2e8).anisotropy == pytest.approx(
        math.log10(6.5))


@pytest.fixture
def third_party_plugin(tmp_path, monkeypatch):
    """A tiny installed distribution 'polyfem-steel' that is not polyfem: a module
    and a dist-info whose entry_points.txt registers two materials, one broken."""
    (tmp_path / "steel_plugin.py").write_text(textwrap.dedent('''
        from polyfem.material import Material, Parameter

        class Steel(Material):
            model = "steel"
            parameters = {"E": Parameter("pN/um^2", "Young's modulus", default=2.0e11,
                                         low=0.0, low_open=True)}

            @property
            def young_modulus(self):
                return self.values["E"]

            @property
            def shear_modulus(self):
                return self.values["E"] / 2.6

            @property
            def poisson_ratio(self):
                return 0.3
    '''))
    info = tmp_path / "polyfem_steel-1.0.dist-info"
    info.mkdir()
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: polyfem-steel\nVersion: 1.0\n")
    (info / "entry_points.txt").write_text(
        f"[{ENTRY_POINT_GROUP}]\nsteel = steel_plugin:Steel\nbroken = steel_plugin:DoesNotExist\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    refresh_registry()
    yield
    sys.modules.pop("steel_plugin", None)
    monkeypatch.undo()
    refresh_registry()


def test_a_third_party_package_adds_a_material_without_editing_polyfem(third_party_plugin):
    """And a plugin that fails to load is reported under its name while the
    others keep working."""
    mats = available_materials()
    assert "steel" in mats and "isotropic" in mats
    assert "broken" not in mats and "broken" in failed_materials()
    steel = make_material("steel")
    from polyfem.beam import Filament

    fil = Filament(1.0, 4, steel, boundary="grafted")
    assert fil.bending_stiffness == pytest.approx(2.0e11 * fil.section.second_moment)
    with pytest.raises(ParameterError, match="plugin 'broken' is installed but failed to load"):
        get_material("broken")


@pytest.mark.parametrize("model,params,match", [
    ("isotropic", {"E": -1.0}, r"material.E must be a finite number in \(0, inf\)"),
    ("isotropic", {"E": float("nan")}, r"material.E must be a finite number"),
    ("isotropic", {"E": 1e9, "nu": 0.5}, r"material.nu must be a finite number in \(-1, 0.5\)"),
    ("isotropic", {"E": 1e9, "nu": -1.2}, r"material.nu"),
    ("isotropic", {"E": 1e9, "chi": 3}, r"unknown parameter\(s\) \['chi'\] for material 'isotropic'"),
    ("transversely-isotropic", {"E1": 1e9}, r"exactly one of chi"),
    ("transversely-isotropic", {"E1": 1e9, "chi": 3, "G12": 1e6}, r"exactly one of chi"),
    ("transversely-isotropic", {"E1": 1e9, "G12": -5.0}, r"material.G12"),
    ("shear-softening", {"E1": 1e9, "chi": 3, "residual_fraction": 0.0}, r"residual_fraction"),
])
def test_bad_material_parameters_raise_naming_the_parameter_and_range(model, params, match):
    with pytest.raises(ParameterError, match=match):
        make_material(model, **params)


def test_unknown_model_lists_the_known_ones():
    with pytest.raises(ParameterError) as err:
        make_material("unobtainium", E=1.0)
    msg = str(err.value)
    assert msg.startswith("material.model must be one of ")
    for name in ["'isotropic'", "'transversely-isotropic'", "'shear-softening'"]:
        assert name in msg
    assert msg.endswith("got 'unobtainium'")


def test_shear_softening_law_is_consistent_and_softens():
    """The nonlinear example plugin: stress = dW/d(strain), tangent = d(stress)/d(strain)
    (finite differences), the small-strain limit is the linear law with G0, and
    V(gamma) tends to the residual slope r k_s G0 A for gamma >> gamma_c."""
    mat = make_material("shear-softening", E1=1.3e9, chi=3, residual_fraction=0.1,
                        slip_strain=0.05)
    law = mat.constitutive_law(HollowCircle())
    rng = np.random.default_rng(0)
    strains = rng.normal(0, [1e-4, 0.2, 0.5], size=(20, 3))
    w, sig, d = law.evaluate(strains)
    h = 1e-7
    for k in range(3):
        e = np.zeros(3)
        e[k] = h
        wp, sp, _ = law.evaluate(strains + e)
        wm, sm, _ = law.evaluate(strains - e)
        assert np.allclose((wp - wm) / (2 * h), sig[:, k], rtol=1e-6, atol=1e-9)
        assert np.allclose((sp - sm) / (2 * h), d[:, :, k], rtol=1e-5, atol=1e-6)
    linear = make_material("transversely-isotropic", E1=1.3e9, chi=3).constitutive_law(HollowCircle())
    _, s_small, _ = law.evaluate([[0.0, 1e-6, 0.0]])
    _, s_lin, _ = linear.evaluate([[0.0, 1e-6, 0.0]])
    assert s_small[0, 1] == pytest.approx(s_lin[0, 1], rel=1e-6)
    _, _, d_big = law.evaluate([[0.0, 2.0, 0.0]])
    assert d_big[0, 1, 1] == pytest.approx(0.1 * linear.shear_stiffness, rel=1e-6)
