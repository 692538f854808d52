"""``compliantctl design`` and ``compliantctl gains show``: the README's main job, formats, errors."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import compliantctl
from compliantctl.cli.main import main

REPO = Path(__file__).resolve().parents[1]
KNEE = REPO / "designs" / "ccub-knee-servo.toml"


def _knee_text() -> str:
    """The knee design with an absolute plant path, to be written anywhere."""
    return KNEE.read_text().replace('plant = "../plants/ccub-knee.toml"',
                                    f'plant = "{(REPO / "plants" / "ccub-knee.toml").as_posix()}"')


def test_readme_main_job(tmp_path, monkeypatch, capsys):
    # `compliantctl design designs/ccub-knee-servo.toml -o out/ccub-knee-gains.json`, run from a clean folder
    monkeypatch.chdir(tmp_path)
    assert main(["design", str(KNEE), "-o", "out/ccub-knee-gains.json"]) == 0, "design command failed"
    out = capsys.readouterr().out
    path = tmp_path / "out" / "ccub-knee-gains.json"
    assert path.is_file(), "the gain file is written, its folder created"
    for fragment in ("closed-loop poles", "spectral radius", "margins", "V_m: gain margin", "phase margin",
                     "plant resonances (undamped): 66.05 Hz", "tracking bandwidth ref_theta_L -> theta_L",
                     "wrote out/ccub-knee-gains.json (json)"):
        assert fragment in out, f"summary lacks {fragment!r}:\n{out}"
    gains = compliantctl.load_gains(path)
    assert gains.controller.inputs == ("theta_m", "theta_L", "ref_theta_L"), f"inputs {gains.controller.inputs}"
    assert gains.spectral_radius < 1, f"closed loop spectral radius {gains.spectral_radius}"
    assert gains.plant_file.resolve() == (REPO / "plants" / "ccub-knee.toml").resolve(), "plant file found again"


def test_summary_poles_match_the_gain_file(tmp_path, capsys):
    path = tmp_path / "g.json"
    assert main(["design", str(KNEE), "-o", str(path)]) == 0, "design command failed"
    out = capsys.readouterr().out
    gains = compliantctl.load_gains(path)
    rho_line = next(line for line in out.splitlines() if "spectral radius" in line)
    printed = float(rho_line.split("spectral radius")[1].strip(" ):;"))
    assert abs(printed - gains.spectral_radius) < 1e-6, f"printed {printed} vs file {gains.spectral_radius}"


@pytest.mark.parametrize("fmt, suffix", [("json", ".json"), ("npz", ".npz"), ("mat", ".mat"), ("yaml", ".yaml")])
def test_every_format_from_the_cli(tmp_path, capsys, fmt, suffix):
    path = tmp_path / f"g{suffix}"
    assert main(["design", str(KNEE), "-o", str(path), "--format", fmt]) == 0, f"{fmt}: design failed"
    assert f"({fmt})" in capsys.readouterr().out, f"{fmt}: summary names the format"
    assert main(["gains", "show", str(path)]) == 0, f"{fmt}: gains show failed"
    out = capsys.readouterr().out
    assert "K (1 x 5):" in out and "theta_L_dot" in out and "u_prev_V_m" in out, f"{fmt}: K with names:\n{out}"
    assert "schema compliantctl-gains/2" in out, f"{fmt}: schema shown"


def test_output_path_and_format_from_the_design_file(tmp_path, capsys):
    text = _knee_text().replace('path = "../out/ccub-knee-gains.json"\nformat = "json"', 'path = "gains/knee.yaml"')
    design = tmp_path / "knee.toml"
    design.write_text(text)
    assert main(["design", str(design)]) == 0, "design without -o uses [output]"
    assert "(yaml)" in capsys.readouterr().out, "format follows the [output] path suffix"
    assert (tmp_path / "gains" / "knee.yaml").is_file(), "[output] path is relative to the design file"


def test_cli_rerun_is_byte_identical(tmp_path, capsys):
    # same depth: the recorded plant and design paths are relative to the gain file's folder
    a, b = tmp_path / "a" / "g.mat", tmp_path / "b" / "g.mat"
    assert main(["design", str(KNEE), "-o", str(a)]) == 0, "design command failed"
    assert main(["design", str(KNEE), "-o", str(b)]) == 0, "design command failed"
    assert a.read_bytes() == b.read_bytes(), "two CLI runs give the same MAT file"


def test_bad_design_file_exits_2_with_a_message(tmp_path, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_text(_knee_text().replace('sample_time = "1 ms"', 'sample_time = "1 kHz"'))
    assert main(["design", str(bad), "-o", str(tmp_path / "g.json")]) == 2, "bad input exits 2"
    err = capsys.readouterr().err
    assert "compliantctl design: error:" in err and "sample_time" in err and "'1 kHz'" in err, err
    assert "Traceback" not in err, "no traceback for a toolbox error"
    assert not (tmp_path / "g.json").exists(), "nothing written"


def test_failed_design_keeps_the_previous_gain_file(tmp_path, capsys):
    out = tmp_path / "g.json"
    assert main(["design", str(KNEE), "-o", str(out)]) == 0, "design command failed"
    before = out.read_bytes()
    text = _knee_text()
    start, end = text.index("[sensors]"), text.index("[output]")
    bad = tmp_path / "undetectable.toml"
    bad.write_text(text[:start] + '[sensors]\ntheta_L_dot = "1e-3 rad/s"\n\n' + text[end:])
    assert main(["design", str(bad), "-o", str(out)]) == 2, "an undetectable design fails"
    err = capsys.readouterr().err
    assert "not detectable" in err and "theta_L_dot" in err, f"explained in control terms: {err}"
    assert out.read_bytes() == before, "the previous gain file is intact"


def test_gains_show_reports_corrupted_file(tmp_path, capsys):
    path = tmp_path / "g.json"
    assert main(["design", str(KNEE), "-o", str(path)]) == 0, "design command failed"
    path.write_text(path.read_text()[:500])
    capsys.readouterr()
    assert main(["gains", "show", str(path)]) == 2, "a truncated gain file exits 2"
    err = capsys.readouterr().err
    assert "corrupted or truncated" in err and str(path) in err, err


def test_gains_show_wrong_version(tmp_path, capsys):
    path = tmp_path / "g.json"
    assert main(["design", str(KNEE), "-o", str(path)]) == 0, "design command failed"
    doc = json.loads(path.read_text())
    doc["schema"] = "compliantctl-gains/3"
    path.write_text(json.dumps(doc))
    capsys.readouterr()
    assert main(["gains", "show", str(path)]) == 2, "expected exit code 2"
    assert "'compliantctl-gains/3' is not supported" in capsys.readouterr().err, "wrong version named"


def test_gains_show_prints_the_gains(tmp_path, capsys):
    path = tmp_path / "w.json"
    assert main(["design", str(REPO / "designs" / "waist-lqg.toml"), "-o", str(path)]) == 0, "design command failed"
    capsys.readouterr()
    assert main(["gains", "show", str(path)]) == 0, "gains show failed"
    out = capsys.readouterr().out
    gains = compliantctl.load_gains(path)
    assert "operating point: " in out and "decoupling_gain = " in out, "tuned lambda shown"
    k_line = next(line for line in out.splitlines() if line.strip().startswith("V3 "))  # K is printed first
    printed = np.array([float(v) for v in k_line.split()[1:]])
    assert np.allclose(printed, gains.K[2], rtol=1e-5), "printed K row V3 equals the file's (6 significant digits)"


def test_console_script_entry_point(tmp_path):
    # the installed entry point runs the same main(); a subprocess checks the whole chain once
    path = tmp_path / "g.json"
    proc = subprocess.run([sys.executable, "-c", "import sys; from compliantctl.cli.main import main; "
                           "sys.exit(main(sys.argv[1:]))", "design", str(KNEE), "-o", str(path)],
                          capture_output=True, text=True, timeout=300, env={"OPENBLAS_NUM_THREADS": "1",
                                                                          "PATH": "/usr/bin:/bin"})
    assert proc.returncode == 0, f"exit {proc.returncode}: {proc.stderr}"
    assert path.is_file(), "gain file written by the subprocess"


def test_unwritable_output_is_a_clean_error(tmp_path, capsys):
    blocker = tmp_path / "not-a-folder"
    blocker.write_text("a file where the output folder should be")
    assert main(["design", str(KNEE), "-o", str(blocker / "g.json")]) == 2, "an unwritable path exits 2"
    err = capsys.readouterr().err
    assert "cannot write the gain file" in err and "Traceback" not in err, err
