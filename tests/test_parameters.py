"""The parameter set: complete, sourced, and every bad value refused with its key and bound."""

from __future__ import annotations

import copy
import math
import re
import tomllib
from importlib import resources

import pytest

from emulator.model import parameters
from emulator.model.parameters import ParameterError
from emulator.model.schema import SCHEMA


def _document() -> dict:
    ref = resources.files("emulator.model") / "parameter_sets" / "kulesza2010.toml"
    return tomllib.loads(ref.read_text(encoding="utf-8"))


def _refused(doc: dict) -> str:
    with pytest.raises(ParameterError) as info:
        parameters.parse(doc, "set.toml")
    return str(info.value)


def test_default_set_has_every_parameter_with_unit_and_source(params):
    expected = {f"{s}.{k}" for s, keys in SCHEMA.items() for k in keys}
    assert set(params.values) == expected
    for name, q in params.values.items():
        assert q.unit and q.source.strip(), name
        assert math.isfinite(q.si), name


def test_values_are_converted_to_si(params):
    assert params.si("brake_valve.V12") == pytest.approx(35321.14e-9)
    assert params.si("brake_valve.D1") == pytest.approx(0.060)
    assert params.si("brake_chambers.V0") == pytest.approx(1e-5)
    assert params.si("supply.p_s") == pytest.approx(800e3)
    assert params.option("relay_valve.exhaust") == "proportional"


def test_unknown_key_is_refused():
    doc = _document()
    doc["brake_valve"]["c9"] = {"value": 1.0, "unit": "N/m", "source": "x"}
    assert "unknown key(s) brake_valve.c9" in _refused(doc)


def test_unknown_section_is_refused():
    doc = _document()
    doc["gearbox"] = {}
    assert "unknown section(s) gearbox" in _refused(doc)


def test_missing_key_is_refused():
    doc = _document()
    del doc["relay_valve"]["cr"]
    assert "missing key relay_valve.cr" in _refused(doc)


def test_wrong_dimension_is_refused():
    doc = _document()
    doc["brake_valve"]["V11"]["unit"] = "mm"
    msg = _refused(doc)
    assert "brake_valve.V11" in msg and "length unit" in msg and "volume" in msg


def test_unknown_unit_is_refused():
    doc = _document()
    doc["air"]["T"]["unit"] = "degC"
    msg = _refused(doc)
    assert "air.T" in msg and "unknown unit 'degC'" in msg


def test_negative_volume_is_refused_with_its_bound():
    doc = _document()
    doc["containers"]["V_z2"]["value"] = -20.0
    msg = _refused(doc)
    assert "containers.V_z2 = -20 L" in msg and "must be > 0 L" in msg


def test_supply_above_1200_kpa_is_refused():
    doc = _document()
    doc["supply"]["p_s"]["value"] = 1250.0
    msg = _refused(doc)
    assert "supply.p_s = 1250 kPa" in msg and "<= 1200 kPa" in msg


def test_long_pipe_outside_5_to_10_m_needs_force():
    doc = _document()
    doc["pipes"]["pipe9_length"]["value"] = 12.0
    msg = _refused(doc)
    assert "pipes.pipe9_length = 12 m" in msg and "5 m to 10 m" in msg and "force" in msg
    forced = parameters.parse(copy.deepcopy(doc), "set.toml", force=True)
    assert forced.si("pipes.pipe9_length") == 12.0 and forced.forced == ("pipes.pipe9_length",)


def test_entry_without_source_is_refused():
    doc = _document()
    del doc["brake_chambers"]["m"]["source"]
    assert "brake_chambers.m lacks source" in _refused(doc)


def test_non_number_value_is_refused():
    doc = _document()
    doc["brake_valve"]["F10"]["value"] = "72"
    assert "brake_valve.F10.value must be a number" in _refused(doc)


def test_bad_option_is_refused():
    doc = _document()
    doc["relay_valve"]["exhaust"] = "leaky"
    msg = _refused(doc)
    assert "relay_valve.exhaust = 'leaky'" in msg and "proportional, switching" in msg


def test_stroke_limit_must_exceed_clearance():
    doc = _document()
    doc["brake_valve"]["q1"]["value"] = 0.9
    msg = _refused(doc)
    assert "brake_valve.q1 = 0.9 mm must be greater than brake_valve.a1 = 1 mm" in msg


def test_bad_toml_names_the_file(tmp_path):
    f = tmp_path / "broken.toml"
    f.write_text("[air\n")
    with pytest.raises(ParameterError, match=r"broken.toml: not valid TOML"):
        parameters.load(f)


def test_override_by_short_name_in_the_sets_unit(params):
    p = params.with_overrides({"c1": 3000})
    assert p.si("brake_valve.c1") == 3000.0 and p.values["brake_valve.c1"].source == "override"


def test_override_with_its_own_unit(params):
    p = params.with_overrides({"pipe8_length": "750 cm"})
    assert p.si("pipes.pipe8_length") == pytest.approx(7.5)


def test_override_of_an_option(params):
    assert params.with_overrides({"exhaust": "switching"}).option("relay_valve.exhaust") == "switching"


def test_override_out_of_range_is_refused(params):
    with pytest.raises(ParameterError, match=r"override: supply.p_s = 1500 kPa .* <= 1200 kPa"):
        params.with_overrides({"p_s": 1500})


def test_override_of_unknown_name_is_refused(params):
    with pytest.raises(ParameterError, match="unknown parameter 'c9'"):
        params.with_overrides({"c9": 1})


def test_cli_assignment_without_equals_is_refused():
    with pytest.raises(ParameterError, match="expected NAME=VALUE"):
        parameters.parse_assignments(["brake_valve.c1"])


def test_a_partial_file_overrides_the_bundled_set(tmp_path):
    from emulator.model.units import PSI_PA

    base = parameters.load()
    part = tmp_path / "fmvss.toml"
    part.write_text(
        '[supply]\np_s = { value = 100, unit = "psi", source = "FMVSS 121" }\n'
        '[pipes]\npipe5_length = "7.5 m"\n'
    )
    p = parameters.load(part)
    assert p.si("supply.p_s") == pytest.approx(100 * PSI_PA)
    assert p.si("pipes.pipe5_length") == pytest.approx(7.5)
    changed = {n for n in base.values if p.si(n) != base.si(n)}
    assert changed == {"supply.p_s", "pipes.pipe5_length"}  # everything else as bundled
    bad = tmp_path / "bad.toml"
    bad.write_text("[supply]\np_z = 1\n")
    where = re.escape(str(bad))
    with pytest.raises(parameters.ParameterError, match=rf"^{where}: unknown parameter 'supply.p_z'"):
        parameters.load(bad)
    outside = tmp_path / "far.toml"
    outside.write_text("[pipes]\npipe5_length = 12\n")
    with pytest.raises(parameters.ParameterError, match="validity range"):
        parameters.load(outside)
    assert parameters.load(outside, force=True).si("pipes.pipe5_length") == 12.0
