"""Case-file errors: every one names the field, the value and what was expected, in one line."""

from __future__ import annotations

import subprocess
import sys
from importlib import resources

import pytest

from finray.casefile import apply_overrides, load_case, load_setup
from finray.errors import CaseError

THREE_LINK = str(resources.files("finray.cases").joinpath("three-link.toml"))

MINIMAL = """\
name = "two"
[[bodies]]
name = "B0"
shape = { type = "circle", radius = 0.5 }
density_ratio = 1.0
[[bodies]]
name = "B1"
parent = "B0"
shape = { type = "ellipse", length = 1.0, width = 0.2 }
density_ratio = 1.0
hinge = { at = [0.6, 0.0], child_offset = [0.5, 0.0], mode = "prescribed", law = { type = "sinusoid", amplitude = 0.5, omega = 1.0 } }
[fluid]
kinematic_viscosity = 0.01
[domain]
size = [4.0, 3.0]
origin = [-2.0, -1.5]
cells_per_length = 10
boundaries = { x = "periodic", y = "noslip" }
[time]
period = 6.283185307179586
periods = 1.0
steps_per_period = 200
"""


def _error(source=MINIMAL, overrides=None, quick=False) -> str:
    with pytest.raises(CaseError) as info:
        load_case(source, overrides, quick)
    return str(info.value)


def test_minimal_case_is_valid():
    spec = load_case(MINIMAL)
    assert [b.name for b in spec.bodies] == ["B0", "B1"]
    assert spec.fluid.nu == 0.01


@pytest.mark.parametrize("overrides,expected", [
    # a bad type names the dotted field, the value and the expectation
    ({"bodies[1].hinge.law.amplitude": "x"}, "bodies[1].hinge.law.amplitude = 'x': expected a number"),
    ({"domain.cells_per_length": 2.5}, "domain.cells_per_length = 2.5: expected an integer"),
    ({"time.periods": -1}, "time.periods = -1: expected a number > 0"),
    ({"time.periods": float("nan")}, "time.periods = nan: expected a finite number"),
    ({"domain.precision": "float16"}, "domain.precision = 'float16': expected one of 'float32' or 'float64'"),
    ({"units": "metric"}, "units = 'metric': expected one of 'SI' or 'case'"),
    ({"solver.mask_shift": 2.0}, "solver.mask_shift = 2.0: expected"),
    ({"solver.lift_origin": "wall"}, "solver.lift_origin = 'wall': expected one of 'band' or 'surface'"),
    ({"output.period_snapshots": -1}, "output.period_snapshots = -1: expected a number >= 0"),
    ({"output.period_snapshots": 2.5}, "output.period_snapshots = 2.5: expected an integer"),
    ({"output.period_snapshts": 5}, "output.period_snapshts: unknown key; did you mean 'period_snapshots'?"),
    ({"bodies[1].hinge.mode": "prescribd"}, "(did you mean 'prescribed'?)"),
    ({"base.x": "fixd"}, "base.x = 'fixd': expected one of 'free', 'prescribed' or 'fixed'"),
    ({"domain.boundaries.x": ["noslip", "outflw"]}, "domain.boundaries.x[1] = 'outflw': expected one of"),
    # unknown keys, with a suggestion
    ({"bodies[1].hinge.law.amplitud": 1.0},
     "bodies[1].hinge.law.amplitud: unknown key; did you mean 'amplitude'?"),
    ({"domain.precison": "float64"}, "domain.precison: unknown key; did you mean 'precision'?"),
    ({"tim.periods": 2.0}, "tim: unknown key; did you mean 'time'?"),
    # unknown law and shape names
    ({"bodies[1].hinge.law.type": "sinusiod"},
     "bodies[1].hinge.law.type = 'sinusiod': unknown type; expected one of 'constant', 'sinusoid'"),
    ({"bodies[0].shape.type": "elipse"}, "bodies[0].shape.type = 'elipse': unknown type"),
    ({"bodies[0].shape": {"radius": 1.0}}, "bodies[0].shape.type: missing; expected one of 'circle'"),
    # the tree
    ({"bodies[1].parent": "B9"}, "bodies[1].parent = 'B9': expected the name of an earlier body (B0)"),
    ({"bodies[1].parent": "b0"}, "did you mean 'B0'?"),
    ({"bodies[0].parent": "B1"}, "bodies[0].parent = 'B1': the first body is the reference body"),
    ({"bodies[1].name": "B0"}, "bodies[1].name = 'B0': expected a unique name"),
    # cross-field rules
    ({"fluid.reynolds": {"value": 100.0, "velocity": 1.0, "length": 1.0}},
     "fluid: give one of 'kinematic_viscosity' or 'reynolds', not"),
    ({"bodies[1].hinge.mode": "passive"}, "bodies[1].hinge: mode = 'passive' takes no motion 'law'"),
    ({"bodies[1].density": 2.0}, "bodies[1]: give one of 'density' or 'density_ratio' or 'mass'"),
    ({"bodies[1].hinge.at": [0.6, 0.0, 0.0]}, "bodies[1].hinge.at = [0.6, 0.0, 0.0]: expected 2 numbers"),
    ({"base.z": "fixed"}, "base.z: not a degree of freedom in 2D"),
    ({"bodies[0].shape": {"type": "ellipsoid", "a": 1.0, "b": 1.0, "c": 1.0}},
     "bodies[0].shape.type = 'ellipsoid': a 3D shape in a 2D case"),
])
def test_override_errors_name_the_field(overrides, expected):
    msg = _error(overrides=overrides)
    assert expected in msg, msg
    assert msg.startswith("case file (with --set): ")
    assert "\n" not in msg


def test_missing_parent_names_the_body():
    text = MINIMAL.replace('parent = "B0"\n', "")
    msg = _error(text)
    assert "bodies[1].parent: missing; expected the name of an earlier body (B0)" in msg


def test_missing_required_table():
    text = MINIMAL.split("[time]")[0]
    assert _error(text) == "case file: time: missing (required)"


def test_midline_conversion_errors():
    midline = ('law = { type = "midline", s = 0.07, ds = 0.01, length = 0.08, period = 1.2, '
               'amplitude = AMP, conversion = "CONV" }')
    sinusoid = 'law = { type = "sinusoid", amplitude = 0.5, omega = 1.0 }'
    text = MINIMAL.replace(sinusoid, midline)
    assert load_case(text.replace("AMP", "0.125").replace("CONV", "arc_length")).bodies[1].hinge.law.conversion == "arc_length"
    msg = _error(text.replace("AMP", "0.125").replace("CONV", "arclength"))
    assert "bodies[1].hinge.law.conversion = 'arclength': expected one of 'eq20' or 'arc_length'" in msg, msg
    # asin needs the midline's rise over a segment below its length: at the tail with A = 0.2 it
    # reaches 1.16 ds (sqrt(e0^2 + e1^2 - 2 e0 e1 cos(2 pi ds / l)) / ds, e the envelope at s and s + ds)
    msg = _error(text.replace("AMP", "0.2").replace("CONV", "arc_length"))
    assert "bodies[1].hinge.law: conversion arc_length needs the midline's rise over a segment below its length ds" in msg, msg
    assert "it reaches 1.16 ds" in msg, msg


def test_several_errors_one_line_each():
    msg = _error(overrides={"bodies[1].hinge.law.amplitude": "x", "domain.h": "small"})
    lines = msg.splitlines()
    assert lines[0] == "case file (with --set): 2 errors"
    assert any("bodies[1].hinge.law.amplitude = 'x': expected a number" in ln for ln in lines[1:])
    assert any("domain.h = 'small': expected a number" in ln for ln in lines[1:])


def test_toml_syntax_error_gives_line_and_column(tmp_path):
    p = tmp_path / "three.toml"
    p.write_text(MINIMAL.replace("kinematic_viscosity = 0.01", "kinematic_viscosity 0.01"))
    with pytest.raises(CaseError) as info:
        load_case(p)
    msg = str(info.value)
    assert msg.startswith(f"case file {p}: TOML syntax error")
    assert "line 13" in msg and "column" in msg


def test_file_errors_name_the_file(tmp_path):
    p = tmp_path / "three.toml"
    p.write_text(MINIMAL.replace("amplitude = 0.5", "amplitude = 'x'"))
    with pytest.raises(CaseError, match=r"^case file .*three\.toml: bodies\[1\]\.hinge\.law\.amplitude = 'x': "
                                        r"expected a number$"):
        load_case(p)
    with pytest.raises(CaseError, match="no such file"):
        load_case(tmp_path / "absent.toml")


def test_override_paths_are_checked():
    assert "bodies has 2 entries (indices 0..1)" in _error(overrides={"bodies[5].name": "x"})
    assert "has no entry named 'b1'; did you mean 'B1'?" in _error(overrides={"bodies.b1.density_ratio": 2.0})
    assert "is a value, not a table" in _error(overrides={"name.x": 1})


def test_overrides_by_body_name_and_index_agree():
    a = load_case(MINIMAL, {"bodies.B1.hinge.law.amplitude": 0.25})
    b = load_case(MINIMAL, {"bodies.1.hinge.law.amplitude": 0.25})
    assert a == b and a.bodies[1].hinge.law.amplitude == 0.25


def test_every_entry_of_a_list_by_star():
    # [*] sets the key in every entry that holds its tables, and creates none there:
    # B0 has no hinge, so bodies[*].hinge... touches B1 alone; a plain key reaches both bodies
    a = load_case(MINIMAL, {"bodies[*].density_ratio": 2.0, "bodies[*].hinge.law.amplitude": 0.25})
    assert [b.density_ratio for b in a.bodies] == [2.0, 2.0]
    assert a.bodies[0].hinge is None and a.bodies[1].hinge.law.amplitude == 0.25
    assert a == load_case(MINIMAL, {"bodies.*.density_ratio": 2.0, "bodies.B1.hinge.law.amplitude": 0.25})
    # an entry named on the way to the list of [*]
    union = {"type": "union", "parts": [{"type": "circle", "radius": 0.5}, {"type": "circle", "radius": 0.4}]}
    c = apply_overrides({"bodies": [{"name": "B0", "shape": union}]}, {"bodies.B0.shape.parts[*].radius": 0.2})
    assert [q["radius"] for q in c["bodies"][0]["shape"]["parts"]] == [0.2, 0.2]
    assert union["parts"][0]["radius"] == 0.5  # the input is not changed
    # a table value goes whole into each entry
    b = load_case(MINIMAL, {"bodies[*].shape": {"type": "circle", "radius": 0.3}})
    assert [(x.shape.type, x.shape.radius) for x in b.bodies] == [("circle", 0.3), ("circle", 0.3)]
    # the set value is still validated in every entry it reaches, and the errors name the entry
    assert "bodies[0].density_ratio = -1: expected a number > 0" in _error(overrides={"bodies[*].density_ratio": -1})
    assert "--set bodies[*].hinge.lw.amplitude: no entry of bodies has hinge.lw" in _error(
        overrides={"bodies[*].hinge.lw.amplitude": 1.0})
    assert "--set domain[*].h: [*] needs a list of entries at domain" in _error(overrides={"domain[*].h": 1.0})


def test_build_errors_name_the_field():
    with pytest.raises(CaseError, match=r"^case file: domain\.size\[0\] = 4\.05: expected a whole number of cells"):
        load_setup(MINIMAL, {"domain.size": [4.05, 3.0]})
    with pytest.raises(CaseError, match=r"bodies\[0\]\.shape\.type = 'union': no mass formula"):
        load_setup(MINIMAL, {"bodies[0].shape": {"type": "union", "parts": [{"type": "circle", "radius": 0.5}]}})


def test_quick_errors_say_so():
    msg = _error(MINIMAL + '[quick]\n"time.perods" = 2.0\n', quick=True)
    assert "(with --quick)" in msg and "time.perods: unknown key; did you mean 'periods'?" in msg


def test_no_code_is_evaluated():
    # an expression is a string to the schema, never a number
    msg = _error(overrides={"bodies[1].hinge.law.omega": "__import__('os').getpid()"})
    assert "bodies[1].hinge.law.omega = \"__import__('os').getpid()\": expected a number" in msg


def test_cli_prints_the_error_without_traceback(tmp_path):
    p = tmp_path / "bad.toml"
    p.write_text(MINIMAL.replace('type = "sinusoid"', 'type = "sinewave"'))
    r = subprocess.run([sys.executable, "-m", "finray.cli", "run", str(p), "--quiet", "--out", str(tmp_path / "o")],
                       capture_output=True, text=True)
    assert r.returncode == 2
    assert "bodies[1].hinge.law.type = 'sinewave': unknown type" in r.stderr
    assert "Traceback" not in r.stderr


def test_set_may_replace_a_field_that_is_wrong_in_the_file(tmp_path):
    # the file is validated once, after the overrides: --set can fix a bad field ...
    p = tmp_path / "three.toml"
    p.write_text(MINIMAL.replace("amplitude = 0.5", "amplitude = 'x'"))
    spec = load_case(p, {"bodies.B1.hinge.law.amplitude": 0.25})
    assert spec.bodies[1].hinge.law.amplitude == 0.25
    # ... but an unrelated --set does not hide it, and the message says which input was read
    with pytest.raises(CaseError, match=r"^case file .*three\.toml \(with --set\): bodies\[1\]\.hinge\.law\.amplitude"
                                        r" = 'x': expected a number$"):
        load_case(p, {"time.periods": 2.0})


def test_quick_does_not_hide_a_field_that_is_wrong_in_the_file():
    # the [quick] table replaces the file's cells_per_length, which is a typo: the quick run
    # reports it (it is the value the full run would read), naming the field and that input
    bad = MINIMAL.replace("cells_per_length = 10", 'cells_per_length = "lots"')
    quick = '[quick]\n"domain.cells_per_length" = 16\n'
    msg = _error(bad + quick, quick=True)
    assert msg == "case file (without --quick): domain.cells_per_length = 'lots': expected an integer"
    msg = _error(bad + quick, {"time.periods": 2.0}, quick=True)
    assert "(without --quick, with --set): domain.cells_per_length = 'lots'" in msg
    # a --set value fixes it for both runs, as it does without --quick
    assert load_case(bad + quick, {"domain.cells_per_length": 12}, quick=True).domain.cells_per_length == 12


@pytest.mark.parametrize("quick_table", [
    '[quick]\n"domain.cells_per_length" = 16\n"time.periods" = 0.5\n"bodies.B1.hinge.law.amplitude" = 0.25\n',
    '[quick]\ndomain.cells_per_length = 16\ntime.periods = 0.5\nbodies.B1.hinge.law.amplitude = 0.25\n',
    '[quick.domain]\ncells_per_length = 16\n[quick.time]\nperiods = 0.5\n'
    '[quick.bodies.B1.hinge.law]\namplitude = 0.25\n',
])
def test_quick_table_in_any_toml_spelling_overrides_only_its_fields(quick_table):
    # TOML reads unquoted dotted keys and [quick.x] sub-tables as nested tables; each entry
    # is still one override, and the rest of the case's table stays (not the whole table replaced)
    spec = load_case(MINIMAL + quick_table, quick=True)
    assert spec.domain.cells_per_length == 16 and spec.time.periods == 0.5
    assert tuple(spec.domain.size) == (4.0, 3.0) and spec.time.steps_per_period == 200
    law = spec.bodies[1].hinge.law
    assert law.amplitude == 0.25 and law.omega == 1.0
    assert load_case(MINIMAL + quick_table).domain.cells_per_length == 10


@pytest.mark.parametrize("quick_table, says", [
    ('[quick]\ntime.perods = 2.0\n', "(with --quick): time.perods: unknown key; did you mean 'periods'?"),
    ('[quick.time]\nperods = 2.0\n', "(with --quick): time.perods: unknown key; did you mean 'periods'?"),
    ('[quick]\nbodies.B7.hinge.law.amplitude = 1\n', "[quick] bodies.B7.hinge.law.amplitude: bodies has no entry named 'B7'"),
])
def test_quick_table_unquoted_or_sub_table_typos_name_the_dotted_field(quick_table, says):
    assert says in _error(MINIMAL + quick_table, quick=True)
