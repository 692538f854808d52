"""Bad sweep input is refused before any run: a swept parameter path that does not exist."""

from __future__ import annotations

from pathlib import Path

import pytest

from compliantctl.cli.main import main

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def waist_gains(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("waist") / "waist-gains.json"
    assert main(["design", str(ROOT / "designs" / "waist-lqg.toml"), "-o", str(out)]) == 0, "waist design"
    return out


@pytest.mark.parametrize("bad, valid", [("load_a.inertiaa", "valid: ['inertia', 'damping']"),
                                        ("actuator1[2].cable_stiffness", "picks an item of a tuple")],
                         ids=["misspelt-field", "item-of-a-non-tuple"])
def test_a_sweep_over_a_missing_parameter_exits_2_before_any_run(waist_gains, tmp_path, capsys, bad, valid):
    # was: every nominal scenario ran first, then the sweep refused the path (no file, no key named)
    text = (ROOT / "designs" / "waist-lqg-verify.toml").read_text()
    text = text.replace('"load_a.inertia" =', f'"{bad}" =').replace(
        'design = "waist-lqg.toml"', f'design = "{ROOT / "designs" / "waist-lqg.toml"}"')
    scenario = tmp_path / "bad-sweep.toml"
    scenario.write_text(text)
    code = main(["verify", str(waist_gains), "--scenario", str(scenario), "--sweep", "4", "--quiet"])
    out, err = capsys.readouterr()
    assert code == 2, f"bad input exits 2, got {code}: {err}"
    assert "scenario pitch-step" not in out, f"no scenario ran before the refusal:\n{out}"
    assert f"{scenario}: [verify.sweep.parameters] '{bad}'" in err and valid in err, err
