"""Parameter files: the shipped cases built in Python as TOML (``finray new NAME`` writes one,
``finray run FILE.toml`` runs it, the run folder keeps the resolved one as parameters.toml),
and their bad input named key by key."""

import json
import tomllib

import pytest

from finray.cases import list_cases
from finray.cli import main

_CYL = ["--set", "res=4", "--set", "t_end=2", "--set", "lx=8", "--set", "ly=6", "--set", "upstream=3"]


@pytest.mark.parametrize("name", sorted(c.name for c in list_cases() if c.case_file is None))
def test_every_python_built_case_has_a_parameter_file_with_its_defaults(tmp_path, name):
    from finray.cases import get_case

    case = get_case(name)
    assert main(["new", name, str(tmp_path)]) == 0
    text = (tmp_path / f"{name}.toml").read_text()
    raw = tomllib.loads(text)
    assert raw["case"] == name and raw["parameters"] == case.defaults and raw.get("quick", {}) == case.quick
    assert set(case.notes) == set(case.defaults)  # every parameter says what it is, as a comment
    table = text.split("[parameters]\n")[1].split("\n\n")[0].splitlines()
    assert len(table) == len(case.defaults) and all(f"  # {case.notes[line.split(' =')[0]]}" in line for line in table)


def test_a_parameter_file_runs_the_case_and_the_folder_keeps_the_run_as_a_file_that_reruns_it(tmp_path, capsys,
                                                                                                  monkeypatch):
    """The file's values, then --quick's [quick] and --set: what the run used (summary.json) and
    what parameters.toml says; parameters.toml run again gives the same drag, to the bit."""
    monkeypatch.chdir(tmp_path)
    assert main(["new", "cylinder-re100"]) == 0
    text = (tmp_path / "cylinder-re100.toml").read_text().replace("cfl = 0.3", "cfl = 0.25")
    (tmp_path / "cyl.toml").write_text(text)
    assert main(["run", "cyl.toml", "--quick", "--quiet", "--out", "a", *_CYL]) == 0
    first = json.loads((tmp_path / "a" / "summary.json").read_text())
    assert first["parameters"]["cfl"] == 0.25 and first["parameters"]["res"] == 4  # the file, then --set
    kept = tomllib.loads((tmp_path / "a" / "parameters.toml").read_text())
    assert kept == {"case": "cylinder-re100", "parameters": first["parameters"]}
    assert main(["run", "a/parameters.toml", "--quiet", "--out", "b"]) == 0
    again = json.loads((tmp_path / "b" / "summary.json").read_text())
    assert again["parameters"] == first["parameters"]
    assert again["headline"]["cd_mean"] == first["headline"]["cd_mean"]
    capsys.readouterr()


@pytest.mark.parametrize("text, message", [
    ('case = "cylinder-re10"', "case = 'cylinder-re10': expected one of cavity-re100"),
    ('case = "cylinder-re10"', "did you mean 'cylinder-re100'?"),
    ('case = "three-link"', "case = 'three-link' has a case file of its own: finray new three-link copies it out"),
    ('case = "cylinder-re100"\n[parameters]\nress = 4', "parameters.ress: unknown key; did you mean 'res'?"),
    ('case = "cylinder-re100"\n[parameters]\nres = 4.5', "parameters.res = 4.5: expected an integer"),
    ('case = "cylinder-re100"\n[parameters]\nt_end = "long"', "parameters.t_end = 'long': expected a number"),
    ('case = "cylinder-re100"\n[paramters]\nres = 4', "paramters: unknown key; did you mean 'parameters'?"),
    ('case = "cylinder-re100"\n[parameters]\nres = 3', "parameter 'res' must be at least 4"),
    ('case = "cylinder-re100"\n[parameters]\nadvection = "quik"', "parameter 'advection' = 'quik'; valid: quick"),
])
def test_bad_parameter_files_name_the_key_the_value_and_what_was_expected(tmp_path, capsys, text, message):
    path = tmp_path / "bad.toml"
    path.write_text(text + "\n")
    assert main(["run", str(path), "--quiet", "--out", str(tmp_path / "x")]) == 2
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err
    assert not (tmp_path / "x").exists()


def test_set_values_on_a_parameter_file_are_checked_against_the_case(tmp_path, capsys):
    path = tmp_path / "cyl.toml"
    assert main(["new", "cylinder-re100", str(path)]) == 0
    assert main(["run", str(path), "--set", "ress=3", "--out", str(tmp_path / "x")]) == 2
    assert "--set: ress: unknown key; did you mean 'res'?" in capsys.readouterr().err
    assert main(["run", str(path), "--set", "res=4.5", "--out", str(tmp_path / "x")]) == 2
    assert "--set: res = 4.5: expected an integer" in capsys.readouterr().err


def test_dry_run_of_a_case_with_its_own_driver_says_so(tmp_path, capsys):
    """flapping-plate runs its own driver (no coupled set-up, no fluid estimate): --dry-run says
    so and writes nothing, from its name or from its parameter file."""
    path = tmp_path / "plate.toml"
    assert main(["new", "flapping-plate", str(path)]) == 0
    capsys.readouterr()
    for source in ("flapping-plate", str(path)):
        assert main(["run", source, "--quick", "--dry-run", "--out", str(tmp_path / "x")]) == 0
        out = capsys.readouterr().out
        assert "flapping-plate (quick): parameters checked; this case runs its own driver" in out
    assert not (tmp_path / "x").exists()


def test_a_sweep_of_a_parameter_file_replaces_the_files_value_of_the_swept_key(tmp_path, capsys):
    path = tmp_path / "cyl.toml"
    assert main(["new", "cylinder-re100", str(path)]) == 0
    path.write_text(path.read_text().replace("cfl = 0.3", "cfl = 0.25"))
    args = ["--set", "t_end=1", "--set", "lx=8", "--set", "ly=6", "--set", "upstream=3"]
    assert main(["run", str(path), "--quiet", "--sweep", "res=4,5", "--out", str(tmp_path / "sw"), *args]) == 0
    for res in (4, 5):
        used = json.loads((tmp_path / "sw" / f"res={res}" / "summary.json").read_text())["parameters"]
        assert used["res"] == res and used["cfl"] == 0.25  # the sweep's value, the file's others
    assert main(["run", str(path), "--sweep", "res=4,5", "--set", "res=6", "--out", str(tmp_path / "x")]) == 2
    assert "--sweep res: the same key is also given with --set" in capsys.readouterr().err
