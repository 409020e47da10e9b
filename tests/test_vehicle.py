"""Vehicle files: the built-ins load; each class of bad input is refused with its key."""

from __future__ import annotations

import re

import pytest

from glider_ocp.errors import InputError
from glider_ocp.vehicle import builtin_vehicles, load_vehicle, parse_vehicle


def test_builtins_load():
    names = builtin_vehicles()
    assert {"kiost_ug400", "kiost_ug400_cd029", "slocum_g2", "seaglider_sg542"} <= set(names)
    for n in names:
        v = load_vehicle(n)
        assert v.name == n
        lo, hi = v.ballast_limits
        assert lo < 0 < hi


def test_every_value_has_unit_and_source(kiost_text):
    """Each numeric line ends in a unit-bearing key (or a dimensionless one) and a comment."""
    from glider_ocp.vehicle import FIELDS

    for n in builtin_vehicles():
        text = load_vehicle(n).text
        for line in text.splitlines():
            m = re.match(r"^(\w+)\s*=\s*[-0-9.]", line)
            if m:
                assert m.group(1) in FIELDS, line
                assert "#" in line, f"{n}: no source comment on {line!r}"


def test_units_converted_once():
    v = load_vehicle("seaglider_sg542")
    assert v.si["pitch_limit"] == pytest.approx(60 * 3.141592653589793 / 180)
    assert v.si["a"] == pytest.approx(0.003836 * 180 / 3.141592653589793)  # per rad
    assert v.si["hull_compressibility"] == pytest.approx(4.18e-10)
    k = load_vehicle("kiost_ug400")
    assert k.si["pump_flow"] == pytest.approx(10e-6)
    assert k.si["ballast_capacity"] == pytest.approx(4e-3)
    assert k.ballast_capacity_kg == pytest.approx(1025 * 4e-3)  # the whole swing


def _edit(text: str, old: str, new: str) -> str:
    assert old in text, old
    return text.replace(old, new, 1)


BAD = [
    ("length_m = 2.2 ", "lenght_m = 2.2 ", r"\[hull\] lenght_m: unknown key"),
    ("mass_kg = 108.0 ", "# removed ", r"\[mass\] mass_kg: missing"),
    ("mass_kg = 108.0 ", 'mass_kg = "heavy" ', r"mass_kg = 'heavy': must be a number"),
    ("length_m = 2.2 ", "length_m = -2.2 ", r"length_m = -2.2: must be a number > 0"),
    ("moving_mass_kg = 12.0 ", "moving_mass_kg = -1.0 ", r"moving_mass_kg = -1.0: must be"),
    ("nose_length_m = 0.5 ", "nose_length_m = 1.6 ", r"Myring sections must fit in length_m"),
    ("ballast_capacity_l = 4.0 ", "ballast_capacity_l = 60.0 ",
     r"ballast_capacity_l = 60: must be <= 27.1 L"),
    ("pitch_limit_deg = 40.0 ", "pitch_limit_deg = 95.0 ",
     r"pitch_limit_deg = 95.0: must be .*<= 90"),
    ('family = "quadratic"', 'family = "magic"', r"family = 'magic': must be one of"),
    ("moving_mass_travel_max_m = 0.1 ", "moving_mass_travel_max_m = -0.2 ",
     r"moving_mass_travel_max_m = -0.2: must be >"),
    ("[limits]", "[limits\n", r"not valid TOML"),
    ("[design]", "[desing]", r"desing: unknown section"),
    ("K_D0_kg_per_m = 5.4 ", "Cd0 = 0.1 ", r"Cd0: unknown key \(not used by the quadratic"),
]


@pytest.mark.parametrize("old,new,pattern", BAD, ids=[b[2][:30] for b in BAD])
def test_bad_vehicle_is_one_clear_line(kiost_text, old, new, pattern):
    with pytest.raises(InputError) as exc:
        parse_vehicle(_edit(kiost_text, old, new), source="bad.toml")
    msg = str(exc.value)
    assert "\n" not in msg
    assert msg.startswith("bad.toml: ")
    assert re.search(pattern, msg), msg


def test_unknown_name_and_missing_file(tmp_path):
    with pytest.raises(InputError, match=r"unknown vehicle; built-in: .*kiost_ug400"):
        load_vehicle("nope")
    with pytest.raises(InputError, match="no such file"):
        load_vehicle(tmp_path / "missing.toml")


def test_with_values_revalidates():
    v = load_vehicle("kiost_ug400")
    assert v.with_values(K_D0_kg_per_m=9.15).si["K_D0"] == 9.15
    with pytest.raises(InputError, match="must fit"):
        v.with_values(tail_length_m=2.0)
