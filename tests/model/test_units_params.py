"""Units, parameters and presets (rig.model.units, rig.model.params)."""

import math

import numpy as np

import pytest

from rig.model import units
from rig.errors import ParameterError
from rig.model.params import Load, Muscle, beta_from_isometric_natural_frequency, preset

# Table 1 of the paper: value in g/mm (or g*s/mm, g) and its printed MKS value.
TABLE1_MKS = [
    ("k from alpha", 79.0, 774.0, units.stiffness_to_si),
    ("k from G0*beta", 47.0, 461.0, units.stiffness_to_si),
    ("ki", 380.0, 3724.0, units.stiffness_to_si),
    ("kp", 103.0, 1010.0, units.stiffness_to_si),
    ("B", 6.4, 63.0, units.viscosity_to_si),
    ("C", 999.0, 9.8, units.force_to_si),
]


@pytest.mark.parametrize("name,paper,mks,conv", TABLE1_MKS, ids=[r[0] for r in TABLE1_MKS])
def test_conversion_matches_table1_mks_column(name, paper, mks, conv):
    # The paper converted with g = 9.8 (we use 9.80665, +0.07 %) and printed
    # 2-4 significant figures (63 N*s/m for 62.8: 0.4 %): 0.6 % covers both.
    assert conv(paper) == pytest.approx(mks, rel=6e-3)


def test_round_trips_and_exact_factors():
    assert units.stiffness_to_si(1.0) == 9.80665          # 1 g/mm = g0 N/m exactly
    assert units.force_to_si(1000.0) == pytest.approx(9.80665, rel=1e-15)  # round-off
    assert units.mass_to_si(300.0) == pytest.approx(0.3, rel=1e-15)        # round-off
    for f, g in [(units.stiffness_to_si, units.stiffness_from_si),
                 (units.viscosity_to_si, units.viscosity_from_si),
                 (units.force_to_si, units.force_from_si), (units.mass_to_si, units.mass_from_si)]:
        assert g(f(123.456)) == pytest.approx(123.456, rel=1e-14)          # round-off


@pytest.mark.parametrize("text,kind,expected", [
    ("66", "stiffness", 66 * 9.80665), ("647N/m", "stiffness", 647.0),
    ("40Ns/m", "viscosity", 40.0), ("4.1", "viscosity", 4.1 * 9.80665),
    ("2.94N", "force", 2.94), ("300", "force", 2.941995), ("0.3kg", "mass", 0.3),
    ("300", "mass", 0.3), ("inf", "stiffness", math.inf), ("1e3", "stiffness", 9806.65),
])
def test_parse_quantity(text, kind, expected):
    assert units.parse_quantity(text, kind, name="--x") == pytest.approx(expected, rel=1e-12)


@pytest.mark.parametrize("text", ["abc", "66 g/cm", "12kg", "--3"])
def test_parse_quantity_rejects(text):
    with pytest.raises(ParameterError, match="--ke"):
        units.parse_quantity(text, "stiffness", name="--ke")


def test_plantaris_preset_is_the_papers_muscle():
    p = preset("plantaris").to_paper_units()
    assert p["ki"] == pytest.approx(220.0, rel=1e-12)  # round-off of the unit round trip
    assert p["kp"] == pytest.approx(90.0, rel=1e-12)
    assert p["B"] == pytest.approx(4.1, rel=1e-12)
    assert p["C"] == pytest.approx(300.0, rel=1e-12)
    # beta derived from the 5 Hz isometric natural frequency: (2 pi 5)^2 / (310/4.1)
    assert p["beta"] == pytest.approx((2 * math.pi * 5) ** 2 / (310 / 4.1), rel=1e-12)
    assert p["beta"] == pytest.approx(13.05, abs=0.01)  # the number in the docs


def test_table1_preset():
    p = preset("table1").to_paper_units()
    assert (p["ki"], p["kp"], p["B"], p["C"]) == pytest.approx((380, 103, 6.4, 999), rel=1e-12)
    assert p["beta"] == pytest.approx(beta_from_isometric_natural_frequency(380, 103, 6.4, 5.0))


@pytest.mark.parametrize("field,value,match", [
    ("ki", -1.0, r"ki = -1 N/m is out of range; allowed: > 0"),
    ("ki", 0.0, r"ki = 0 N/m"), ("kp", -0.5, r"kp = -0.5 N/m .*>= 0"),
    ("B", math.nan, r"B = nan N\*s/m"), ("C", math.inf, r"C = inf N"),
    ("beta", 0.0, r"beta = 0 1/s"),
])
def test_bad_muscle_values(field, value, match):
    kw = preset("plantaris").to_si()
    kw[field] = value
    with pytest.raises(ParameterError, match=match):
        Muscle(**kw)


@pytest.mark.parametrize("kw,match", [
    ({"ke": -1.0}, r"ke = -1 N/m"), ({"ke": 1.0, "M": -0.1}, r"M = -0.1 kg"),
    ({"ke": 1.0, "D": math.nan}, r"D = nan N\*s/m"),
    ({"ke": math.inf, "M": 0.3}, r"must be 0 when ke = inf"),
])
def test_bad_load_values(kw, match):
    with pytest.raises(ParameterError, match=match):
        Load(**kw)


def test_unknown_preset():
    with pytest.raises(ParameterError, match="'frog' is not a preset"):
        preset("frog")


# --------------------------------------------------------------------------- Load <-> JSON

#: One load of each kind, in the paper's units (g/mm, g of mass, g*s/mm).
LOAD_KINDS = {
    "elastic": {"ke": 66.0},
    "isometric": {"ke": math.inf},
    "mass": {"ke": 66.0, "M": 300.0},
    "damped": {"ke": 20.0, "M": 100.0, "D": 0.5},
}


@pytest.mark.parametrize("kind", sorted(LOAD_KINDS))
@pytest.mark.parametrize("form", ["si", "paper", "paper_named"])
def test_load_dict_round_trip_through_json(kind, form):
    import json
    load = Load.from_paper_units(**LOAD_KINDS[kind])
    d = json.loads(json.dumps(load.to_dict(form), allow_nan=False))   # JSON has no inf
    back = Load.from_dict(d, form)
    assert back.is_isometric == load.is_isometric
    if form == "si":
        assert back == load                                  # no conversion: exact
    else:
        # one division and one multiplication by g0 = 9.80665, each rounded: 2 ulp
        for k in ("ke", "M", "D"):
            assert getattr(back, k) == pytest.approx(getattr(load, k), rel=4.5e-16)


def test_load_dict_values_and_keys():
    # the values by hand: 66 g/mm = 66 * 9.80665 N/m, 300 g = 0.3 kg,
    # 0.5 g*s/mm = 0.5 * 9.80665 N*s/m
    load = Load.from_paper_units(ke=66.0, M=300.0, D=0.5)
    assert load.to_dict() == {"ke": 66 * 9.80665, "M": 0.3, "D": 0.5 * 9.80665}
    assert list(load.to_dict("paper")) == ["ke", "M", "D"]
    assert load.to_dict("paper") == pytest.approx({"ke": 66.0, "M": 300.0, "D": 0.5},
                                                  rel=2.3e-16)   # x*g0/g0: 2 half-ulp roundings
    named = load.to_dict("paper_named")
    assert list(named) == ["isometric", "ke_g_per_mm", "M_g", "D_g_s_per_mm"]
    assert named["isometric"] is False
    assert named["M_g"] == pytest.approx(300.0, rel=2.3e-16)    # 300*1e-3/1e-3: 2 roundings
    # the isometric ke is written as null, in every form (files and JSON outputs)
    assert Load.isometric().to_dict() == {"ke": None, "M": 0.0, "D": 0.0}
    assert Load.isometric().to_dict("paper")["ke"] is None
    assert Load.isometric().to_dict("paper_named") == {"isometric": True, "ke_g_per_mm": None,
                                                        "M_g": 0.0, "D_g_s_per_mm": 0.0}
    assert Load.from_dict({"ke": 5.0}) == Load(ke=5.0)     # M, D default to 0 as in Load()


@pytest.mark.parametrize("d, form, error, match", [
    ({"ke": 5.0, "m": 1.0}, "si", TypeError, "keys"),
    ({"M": 1.0}, "si", TypeError, "ke required"),
    ([5.0, 0.0, 0.0], "si", TypeError, "mapping"),
    ({"ke": -5.0}, "si", ParameterError, "ke = -5 N/m"),
    ({"ke": None, "M": 0.3}, "si", ParameterError, "must be 0 when ke = inf"),
    ({"isometric": True, "ke_g_per_mm": 66.0, "M_g": 0.0, "D_g_s_per_mm": 0.0},
     "paper_named", ParameterError, "disagrees"),
    ({"ke": 5.0}, "cgs", ParameterError, "not a load form"),
])
def test_load_from_bad_dict(d, form, error, match):
    with pytest.raises(error, match=match):
        Load.from_dict(d, form)


def test_load_to_dict_unknown_form():
    with pytest.raises(ParameterError, match="form = 'cgs'.*allowed: si, paper, paper_named"):
        Load(ke=1.0).to_dict("cgs")


@pytest.mark.parametrize("make, name", [
    (lambda: Load(ke="66"), "ke"),            # "66" on the command line is g/mm, not N/m
    (lambda: Load(ke=20.0, M=True), "M"),
    (lambda: Muscle(ki="2157", kp=1.0, B=1.0, C=1.0, beta=1.0), "ki"),
])
def test_the_si_constructors_refuse_words_and_bools(make, name):
    with pytest.raises(ParameterError, match=rf"{name} = .*takes numbers in SI.*from_paper_units"):
        make()


def test_numpy_numbers_are_still_numbers():
    assert Load(ke=np.float64(3.0)).ke == 3.0 and Load(ke=np.int64(3)).ke == 3.0
