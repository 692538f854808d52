"""Gain files: round trip in every encoding, determinism, atomic writes, clear errors on bad files.

The loaded controller is checked against the designed one entry by entry (exact: every
encoding stores IEEE doubles losslessly), and the file contents against independent readers
(``json``, ``np.load(allow_pickle=False)``, ``scipy.io.loadmat``, ``yaml.safe_load``).
"""

from __future__ import annotations

import json
import math
import os
from pathlib import Path

import numpy as np
import pytest
import yaml
from scipy.io import loadmat

import compliantctl
from compliantctl.designer import design
from compliantctl.errors import GainFileError
from compliantctl.io import gain_encodings, gain_file
from compliantctl.io.design_file import read_design
from compliantctl.io.gain_numbers import MARGIN_DIGITS, POLE_DECIMALS, SIGNIFICANT_DIGITS, canonical_poles, canonical_tree
from compliantctl.io.gain_file import GAIN_FORMATS, GAIN_SCHEMA, MATRIX_NAMES, encode_gains, load_gains, write_gains
from compliantctl.io.plant_file import file_sha256

REPO = Path(__file__).resolve().parents[1]
KNEE = REPO / "designs" / "ccub-knee-servo.toml"
SUFFIX = {"json": ".json", "npz": ".npz", "mat": ".mat", "yaml": ".yaml"}


@pytest.fixture(scope="module")
def knee():
    return design(read_design(KNEE))


@pytest.fixture(scope="module")
def waist():
    return design(read_design(REPO / "designs" / "waist-lqg.toml"))


@pytest.mark.parametrize("fmt", GAIN_FORMATS)
def test_round_trip_every_format(tmp_path, knee, fmt):
    path = write_gains(knee.gains, tmp_path / f"gains{SUFFIX[fmt]}")
    g = compliantctl.load_gains(path)
    ref = knee.gains
    for name in MATRIX_NAMES:
        assert np.array_equal(getattr(g, name), getattr(ref, name)), f"{fmt}: {name} differs after the round trip"
        assert g.labels[name] == ref.labels[name], f"{fmt}: {name} labels {g.labels[name]} vs {ref.labels[name]}"
    c, rc = g.controller, ref.controller
    for m in "ABCD":
        assert np.array_equal(getattr(c, m), getattr(rc, m)), f"{fmt}: controller {m} differs"
    assert (c.states, c.inputs, c.outputs, c.Ts, c.delay_steps, c.form) == (
        rc.states, rc.inputs, rc.outputs, rc.Ts, rc.delay_steps, rc.form), f"{fmt}: controller names/Ts/form differ"
    assert np.array_equal(np.sort_complex(g.closed_loop_poles), np.sort_complex(ref.closed_loop_poles)), (
        f"{fmt}: poles differ")
    assert {k: dict(v) for k, v in g.margins.items()} == {k: dict(v) for k, v in ref.margins.items()}, (
        f"{fmt}: margins differ")
    assert g.sensors == ref.sensors and g.references == ref.references, f"{fmt}: sensors/references differ"
    assert g.plant_file.resolve() == (REPO / "plants" / "ccub-knee.toml").resolve(), f"{fmt}: plant path {g.plant_file}"
    assert g.design_file.resolve() == KNEE.resolve(), f"{fmt}: design path {g.design_file}"
    assert g.plant_sha256 == file_sha256(REPO / "plants" / "ccub-knee.toml"), f"{fmt}: plant SHA-256"
    assert g.design_sha256 == file_sha256(KNEE), f"{fmt}: design SHA-256"
    md, rmd = g.metadata, ref.metadata
    assert md["plant"]["parameters"] == rmd["plant"]["parameters"], f"{fmt}: plant parameters differ"
    assert md["plant"]["labels"] == rmd["plant"]["labels"], f"{fmt}: plant labels differ"
    assert g.plant_changes == ref.plant_changes and g.plant_changes, f"{fmt}: plant changes differ"
    assert md["units"] == rmd["units"], f"{fmt}: units differ"
    assert md["design"] == rmd["design"], f"{fmt}: design methods differ"
    assert md["schema"] == GAIN_SCHEMA and md["toolbox_version"] == compliantctl.__version__, f"{fmt}: versions"


@pytest.mark.parametrize("fmt", GAIN_FORMATS)
def test_round_trip_mimo_waist(tmp_path, waist, fmt):
    g = load_gains(write_gains(waist.gains, tmp_path / f"w{SUFFIX[fmt]}"))
    assert g.controller.outputs == ("V1", "V2", "V3"), f"{fmt}: waist commands {g.controller.outputs}"
    assert np.array_equal(g.K, waist.gains.K) and np.array_equal(g.Ki, waist.gains.Ki), f"{fmt}: waist gains"
    tuned = dict(waist.spec.changed_parameters)
    recorded = {c.dotted: c.value for c in g.plant_changes if c.kind == "set"}
    assert recorded["decoupling_gain"] == canonical_tree(tuned)["decoupling_gain"], f"{fmt}: tuned lambda"
    assert recorded["decoupling_gain"] == tuned["decoupling_gain"], f"{fmt}: the lambda the design used, exactly"


def test_loaded_controller_steps_like_the_designed_one(tmp_path, knee):
    g = load_gains(write_gains(knee.gains, tmp_path / "g.json"))
    rng = np.random.default_rng(3)
    x1 = x2 = knee.controller.initial_state()
    for _ in range(20):
        v = rng.normal(size=len(g.controller.inputs)) * 1e-3
        x1, u1 = knee.controller.step(x1, v)
        x2, u2 = g.controller.step(x2, v)
        assert np.array_equal(u1, u2), "commands of the loaded controller differ"
    assert np.array_equal(x1, x2), "states of the loaded controller differ"


@pytest.mark.parametrize("fmt", GAIN_FORMATS)
def test_same_design_file_gives_byte_identical_files(tmp_path, fmt):
    first = write_gains(design(read_design(KNEE)).gains, tmp_path / "a" / f"g{SUFFIX[fmt]}").read_bytes()
    second = write_gains(design(read_design(KNEE)).gains, tmp_path / "b" / f"g{SUFFIX[fmt]}").read_bytes()
    assert first == second, f"{fmt}: two runs of the same design differ"
    assert b"Created on" not in first, f"{fmt}: no timestamp in the file"


def test_json_is_canonical_and_readable_by_plain_json(tmp_path, knee):
    path = write_gains(knee.gains, tmp_path / "g.json")
    text = path.read_text()
    doc = json.loads(text)
    assert json.dumps(doc, sort_keys=True, indent=1, ensure_ascii=True) + "\n" == text, "sorted keys, fixed layout"
    assert doc["schema"] == GAIN_SCHEMA, "schema string"
    assert doc["plant"]["file"] == os.path.relpath(REPO / "plants" / "ccub-knee.toml", tmp_path), (
        "plant file recorded relative to the gain file")
    k = np.array(doc["gains"]["K"]["data"])
    assert np.array_equal(k, knee.gains.K), "K as list of rows"


def test_npz_mat_yaml_are_readable_by_their_own_tools(tmp_path, knee):
    z = np.load(write_gains(knee.gains, tmp_path / "g.npz"), allow_pickle=False)
    assert np.array_equal(z["gains/K/data"], knee.gains.K), "npz: K under gains/K/data"
    assert list(z["controller/inputs"]) == list(knee.controller.inputs), "npz: names as unicode arrays"
    m = loadmat(write_gains(knee.gains, tmp_path / "g.mat"), squeeze_me=True, struct_as_record=False)
    assert np.allclose(np.atleast_2d(m["gains"].K.data), knee.gains.K, rtol=0, atol=0), "mat: gains.K.data"
    assert m["plant"].parameters.load.inertia == 0.09, "mat: nested parameter struct"
    y = yaml.safe_load(write_gains(knee.gains, tmp_path / "g.yaml").read_text())
    params = y["ccub_knee_servo"]["ros__parameters"]
    assert params["gains"]["K"]["data"] == knee.gains.K.ravel().tolist(), "yaml: flat row-major data"
    assert params["sample_time"] == 1e-3, "yaml: Ts"


# ---------------------------------------------------------------------------- atomic writes
@pytest.fixture
def old_file(tmp_path):
    path = tmp_path / "gains.json"
    path.write_text("previous gain file")
    return path


def _no_temp_files(folder: Path) -> list[str]:
    return [p.name for p in folder.iterdir() if p.name.endswith(".tmp")]


def test_failure_in_the_rename_leaves_the_old_file(monkeypatch, knee, old_file):
    def boom(src, dst):
        raise OSError("simulated crash before the rename")
    monkeypatch.setattr(gain_file.os, "replace", boom)
    with pytest.raises(OSError, match="simulated"):
        write_gains(knee.gains, old_file)
    assert old_file.read_text() == "previous gain file", "the previous gain file must be intact"
    assert _no_temp_files(old_file.parent) == [], "the temporary file is removed"


def test_failure_mid_write_leaves_the_old_file(monkeypatch, knee, old_file):
    real_fdopen = os.fdopen

    class HalfWriter:
        def __init__(self, fh):
            self.fh = fh

        def __enter__(self):
            return self

        def __exit__(self, *exc):
            self.fh.close()
            return False

        def write(self, data):
            self.fh.write(data[: len(data) // 2])
            raise OSError("simulated disk full mid-write")

    monkeypatch.setattr(gain_file.os, "fdopen", lambda fd, mode: HalfWriter(real_fdopen(fd, mode)))
    with pytest.raises(OSError, match="mid-write"):
        write_gains(knee.gains, old_file)
    assert old_file.read_text() == "previous gain file", "the previous gain file must be intact"
    assert _no_temp_files(old_file.parent) == [], "the half-written temporary file is removed"


def test_failure_while_encoding_leaves_the_old_file(monkeypatch, knee, old_file):
    def boom(*args, **kwargs):
        raise RuntimeError("simulated encoder failure")
    monkeypatch.setattr(gain_encodings.json, "dumps", boom)
    with pytest.raises(RuntimeError, match="encoder"):
        write_gains(knee.gains, old_file)
    assert old_file.read_text() == "previous gain file", "encoding happens before the file is touched"


def test_interrupt_leaves_the_old_file(monkeypatch, knee, old_file):
    def interrupted(fd):
        raise KeyboardInterrupt
    monkeypatch.setattr(gain_file.os, "fsync", interrupted)
    with pytest.raises(KeyboardInterrupt):
        write_gains(knee.gains, old_file)
    assert old_file.read_text() == "previous gain file", "Ctrl-C mid-write leaves the previous file"
    assert _no_temp_files(old_file.parent) == [], "the temporary file is removed on interrupt"


def test_suffix_and_format_must_agree(tmp_path, knee):
    with pytest.raises(GainFileError, match="suffix '.json' means json, but the format is mat"):
        write_gains(knee.gains, tmp_path / "g.json", "mat")
    with pytest.raises(GainFileError, match="unknown suffix '.txt'"):
        write_gains(knee.gains, tmp_path / "g.txt")
    assert list(tmp_path.iterdir()) == [], "nothing written on a refused format"


# ---------------------------------------------------------------------------- bad gain files
@pytest.fixture
def good_json(tmp_path, knee):
    return write_gains(knee.gains, tmp_path / "g.json")


def _edit(path: Path, fn) -> Path:
    doc = json.loads(path.read_text())
    fn(doc)
    path.write_text(json.dumps(doc))
    return path


@pytest.mark.parametrize("fmt", GAIN_FORMATS)
def test_truncated_file_is_a_clear_error(tmp_path, knee, fmt):
    path = write_gains(knee.gains, tmp_path / f"g{SUFFIX[fmt]}")
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])
    with pytest.raises(GainFileError) as info:
        load_gains(path)
    msg = str(info.value)
    assert str(path) in msg, f"{fmt}: the message names the file: {msg}"
    assert any(w in msg for w in ("corrupted or truncated", "missing required key")), f"{fmt}: {msg}"


@pytest.mark.parametrize("fmt", GAIN_FORMATS)
def test_corrupted_bytes_are_a_clear_error(tmp_path, knee, fmt):
    path = write_gains(knee.gains, tmp_path / f"g{SUFFIX[fmt]}")
    rng = np.random.default_rng(11)
    data = bytearray(path.read_bytes())
    for start in (len(data) // 3, len(data) // 2, 2 * len(data) // 3):  # inside the numbers, not a header
        broken = bytearray(data)
        broken[start:start + 8] = rng.integers(0, 256, size=8, dtype=np.uint8).tobytes()
        path.write_bytes(bytes(broken))
        try:
            loaded = load_gains(path)
        except GainFileError as exc:
            assert str(path) in str(exc), f"{fmt}: the message names the file: {exc}"
            continue
        # bytes that carry no data (a zip local header's date, padding) may change harmlessly;
        # what must never happen is a silently different controller
        for m in "ABCD":
            assert np.array_equal(getattr(loaded.controller, m), getattr(knee.gains.controller, m)), (
                f"{fmt}: corruption at byte {start} changed controller {m} without an error")


def test_a_changed_number_that_still_parses_is_caught(good_json):
    text = good_json.read_text()
    doc = json.loads(text)
    k00 = doc["gains"]["K"]["data"][0][0]
    doc["gains"]["K"]["data"][0][0] = k00 * (1 + 1e-12)
    good_json.write_text(json.dumps(doc))
    with pytest.raises(GainFileError, match="gains_sha256 does not match"):
        load_gains(good_json)


@pytest.mark.parametrize("case, edit, fragments", [
    ("wrong-version", lambda d: d.update(schema="compliantctl-gains/0"),
     ["schema 'compliantctl-gains/0' is not supported", "compliantctl-gains/2", "compliantctl design"]),
    ("missing-top-key", lambda d: d.pop("sample_time"), ["missing required key 'sample_time'"]),
    ("missing-nested-key", lambda d: d["gains"].pop("Ki"), ["missing required key 'gains.Ki'"]),
    ("missing-matrix-data", lambda d: d["controller"]["Ad"].pop("data"), ["missing required key 'data'"]),
    ("shape-vs-names", lambda d: d["gains"]["K"]["data"][0].pop(), ["gains.K.data has 4 entries", "need 5"]),
    ("names-disagree", lambda d: d["gains"]["L"].update(rows=d["gains"]["L"]["rows"][::-1]),
     ["gains.L is labelled rows", "expected rows"]),
    ("non-finite", lambda d: d["gains"]["K"]["data"][0].__setitem__(0, None), ["gains.K.data"]),
    ("bad-ts", lambda d: d.update(sample_time=-1e-3), ["sample_time = -0.001 s; expected > 0 s"]),
    ("bad-delay", lambda d: d.update(delay_steps=3), ["delay_steps = 3.0; expected 0 or 1"]),
    ("inputs-order", lambda d: d["controller"].update(inputs=d["controller"]["inputs"][::-1]),
     ["controller.inputs", "should be the sensors then ref_<reference>"]),
    ("not-a-table", lambda d: d.update(margins=[1, 2]), ["margins: expected a table"]),
    ("missing-digest", lambda d: d.pop("gains_sha256"), ["missing required key 'gains_sha256'"]),
])
def test_invalid_gain_file_messages(good_json, case, edit, fragments):
    path = _edit(good_json, edit)
    with pytest.raises(GainFileError) as info:
        load_gains(path)
    msg = str(info.value)
    assert str(path) in msg, f"{case}: the message names the file: {msg}"
    for frag in fragments:
        assert frag in msg, f"{case}: {frag!r} not in {msg!r}"


def test_empty_missing_and_unknown_files(tmp_path):
    empty = tmp_path / "g.json"
    empty.write_bytes(b"")
    with pytest.raises(GainFileError, match="empty"):
        load_gains(empty)
    with pytest.raises(GainFileError, match="gain file not found"):
        load_gains(tmp_path / "absent.json")
    odd = tmp_path / "g.pickle"
    odd.write_bytes(b"\x80\x04")
    with pytest.raises(GainFileError, match="unknown gain file suffix"):
        load_gains(odd)


def test_npz_with_pickled_objects_is_refused(tmp_path):
    path = tmp_path / "g.npz"
    np.savez(path, schema=np.array([{"evil": 1}], dtype=object))
    with pytest.raises(GainFileError, match="holds Python objects"):
        load_gains(path)


def test_yaml_must_be_a_ros_parameter_file(tmp_path):
    path = tmp_path / "g.yaml"
    path.write_text("a: 1\nb: 2\n")
    with pytest.raises(GainFileError, match="one node"):
        load_gains(path)
    path.write_text("node: {params: {}}\n")
    with pytest.raises(GainFileError, match="ros__parameters"):
        load_gains(path)


def test_infinite_margins_survive_json(tmp_path, knee):
    import dataclasses
    margins = {"V_m": {**dict(knee.gains.margins["V_m"]), "gain_margin": math.inf,
                       "phase_crossover_frequency": math.nan}}
    gains = dataclasses.replace(knee.gains, margins=margins)
    for fmt in GAIN_FORMATS:
        path = tmp_path / f"inf{SUFFIX[fmt]}"
        if fmt == "json":
            assert json.loads(encode_gains(gains, path))["margins"]["V_m"]["gain_margin"] is None, "JSON: null"
        m = load_gains(write_gains(gains, path)).margins["V_m"]
        assert m["gain_margin"] == math.inf, f"{fmt}: infinite gain margin read back as {m['gain_margin']}"
        assert math.isnan(m["phase_crossover_frequency"]), f"{fmt}: undefined frequency read back as NaN"


def test_byte_identical_across_processes_and_thread_counts(tmp_path, knee):
    # another interpreter with two BLAS threads must write the very same bytes
    import subprocess
    import sys
    here = write_gains(knee.gains, tmp_path / "a" / "g.json").read_bytes()
    there = tmp_path / "b" / "g.json"
    code = ("import sys; from compliantctl.designer import design; "
            "from compliantctl.io.design_file import read_design; from compliantctl.io.gain_file import write_gains; "
            "write_gains(design(read_design(sys.argv[1])).gains, sys.argv[2])")
    proc = subprocess.run([sys.executable, "-c", code, str(KNEE), str(there)], capture_output=True, text=True,
                          timeout=300, env={**os.environ, "OPENBLAS_NUM_THREADS": "2"})
    assert proc.returncode == 0, f"subprocess failed: {proc.stderr}"
    assert there.read_bytes() == here, "a second process (2 BLAS threads) wrote different bytes"


# ---------------------------------------------------------------------------- canonical numbers
def _design_perturbed(path, **changes):
    """The design of ``path`` with plant parameters multiplied by (1 + relative change)."""
    import dataclasses
    spec = read_design(path)
    params = spec.model.params
    values = {}
    for dotted, rel in changes.items():
        node = params
        for part in dotted.split("__"):
            node = getattr(node, part)
        values[dotted] = node * (1 + rel)
    return design(dataclasses.replace(spec, model=spec.model.rebuilt(**values)))


def _numbers(tree, prefix=""):
    """Every number of a decoded JSON gain document, by its path."""
    if isinstance(tree, dict):
        for k, v in tree.items():
            yield from _numbers(v, f"{prefix}.{k}")
    elif isinstance(tree, list):
        for i, v in enumerate(tree):
            yield from _numbers(v, f"{prefix}[{i}]")
    elif isinstance(tree, float):
        yield prefix, tree


def _one_rounding_step_apart(a: float, b: float, *, decimals: int | None = None,
                             digits: int = SIGNIFICANT_DIGITS) -> bool:
    """a and b differ by one unit of the SIGNIFICANT_DIGITS-th digit (or of the ``decimals``-th
    decimal place: the poles), i.e. a rounding boundary lay between the two raw values, not by
    raw last bits or by an uncleaned zero."""
    if decimals is not None:
        return math.isclose(abs(a - b), 10.0 ** -decimals, rel_tol=1e-3)
    if a == 0.0 or b == 0.0 or (a > 0) != (b > 0):
        return False
    step = 10.0 ** (math.floor(math.log10(max(abs(a), abs(b)))) - digits + 1)
    return math.isclose(abs(a - b), step, rel_tol=1e-3) or math.isclose(abs(a - b), step / 10, rel_tol=1e-3)


@pytest.mark.parametrize("path, changes", [
    (KNEE, {"load__inertia": 1e-14}),
    (KNEE, {"gear_stiffness": -3e-14, "drive__rotor_inertia": 2e-14}),
    (REPO / "designs" / "ankle-sea.toml", {"load__inertia": 1e-14}),
    (REPO / "designs" / "waist-lqg.toml", {"load_a__inertia": 1e-14}),
], ids=["knee-inertia", "knee-stiffness", "ankle-inertia", "waist-inertia"])
def test_gain_file_bytes_do_not_rest_on_the_last_bits(tmp_path, path, changes):
    # A 1e-14 change of the inputs moves the raw results by far more than a CPU does (the
    # Riccati solution and the defective pole clusters amplify it). Rounding cannot promise
    # the same bytes (a raw value may straddle a rounding boundary, here or on another CPU),
    # so the test asks what canonical numbers do promise: every number that differs differs by
    # one rounding step, never by raw last bits, a split pole cluster or a structural zero's
    # noise; and where no number differs, every encoding is byte-identical.
    reference, moved = design(read_design(path)), _design_perturbed(path, **changes)
    raw = np.abs(reference.regulator.K - moved.regulator.K).max() / np.abs(reference.regulator.K).max()
    assert raw > 1e-15, f"the perturbation does not reach the computed gains ({raw:.1e}): the test is not sensitive"
    docs = [dict(_numbers(json.loads(encode_gains(r.gains, tmp_path / "g.json")))) for r in (reference, moved)]
    assert docs[0].keys() == docs[1].keys(), "the same numbers are written"
    differing = {k: (docs[0][k], docs[1][k]) for k in docs[0]
                 if docs[0][k] != docs[1][k] and not (math.isnan(docs[0][k]) and math.isnan(docs[1][k]))}
    unexplained = {k: v for k, v in differing.items()
                   if not _one_rounding_step_apart(*v, decimals=POLE_DECIMALS if "closed_loop_poles" in k else None,
                                                   digits=MARGIN_DIGITS if k.startswith(".margins") else SIGNIFICANT_DIGITS)}
    assert not unexplained, f"{path.name}: numbers that moved by more or less than one rounding step: {unexplained}"
    if not differing:
        for fmt in GAIN_FORMATS:
            a = encode_gains(reference.gains, tmp_path / f"g{SUFFIX[fmt]}")
            b = encode_gains(moved.gains, tmp_path / f"g{SUFFIX[fmt]}")
            assert a == b, f"{path.name} {fmt}: same numbers, different bytes"


def test_canonical_numbers_are_within_the_stated_bound(knee):
    # the gains a file holds are the designed ones to 12 significant digits (or structural zeros)
    bound = 0.5 * 10.0 ** (1 - SIGNIFICANT_DIGITS)
    raw = {"K": knee.regulator.K, "Ki": knee.regulator.Ki, "Nx": knee.regulator.Nx, "Nu": knee.regulator.Nu,
           "L": knee.observer.M if knee.gains.controller.form == "current" else knee.observer.L}
    for name, exact in raw.items():
        exact, held = np.asarray(exact, dtype=float), np.asarray(getattr(knee.gains, name))
        zero = held == 0
        rel = np.abs(held[~zero] - exact[~zero]) / np.abs(exact[~zero])
        assert rel.size == 0 or rel.max() <= bound * (1 + 1e-12), f"{name}: rounding error {rel.max():.1e} > {bound}"
        scale = max(np.abs(np.vstack([knee.regulator.Nx, knee.regulator.Nu])).max() if name in ("Nx", "Nu") else 0,
                    np.abs(exact).max())
        assert np.all(np.abs(exact[zero]) <= 1e-8 * scale), f"{name}: a genuine entry was written as 0"
    # poles: the deadbeat pair of the delay state (a defective eigenvalue at z = 0) is written as 0
    poles = np.asarray(knee.gains.closed_loop_poles)
    assert np.sum(poles == 0) == 2, f"the knee's double pole at z = 0 is not written as 0: {poles}"
    exact = np.sort_complex(np.asarray(knee.report.checks.poles))
    assert np.abs(np.sort_complex(poles) - exact).max() < 1e-8, "the written poles are the computed ones"


def test_canonical_poles_merge_a_split_defective_eigenvalue():
    # a 4x4 Jordan block at z = 0.5 and a pair: eig scatters the block over a ring of radius
    # ~eps^(1/4) that depends on the rounding; its mean (the trace) does not
    rng = np.random.default_rng(11)
    a = np.diag([0.5] * 4 + [0.0, 0.0]) + np.diag([1e-2, 1e-2, 1e-2, 0, 0], 1)
    a[4:, 4:] = [[0.3, 0.4], [-0.4, 0.3]]
    t = np.eye(6) + 0.3 * rng.standard_normal((6, 6))
    a = t @ a @ np.linalg.inv(t)
    written = []
    for _ in range(4):
        z = np.linalg.eigvals(a * (1 + 1e-15 * rng.standard_normal(a.shape)))
        assert np.abs(z[np.abs(z - 0.5) < 0.1] - 0.5).max() > 1e-6, "the block should split visibly"
        written.append(canonical_poles(z))
    for w in written[1:]:
        assert np.array_equal(w, written[0]), f"canonical poles depend on the rounding: {w} vs {written[0]}"
    assert np.sum(written[0] == 0.5) == 4 and np.sum(np.abs(written[0] - (0.3 + 0.4j)) < 1e-9) == 1, \
        f"cluster mean 0.5 (4 times) and the pair 0.3 ± 0.4j expected, got {written[0]}"


def test_trim_tables_hold_no_rounding_noise():
    # the waist's holding V2 is 0 by symmetry; a solve leaves ~6e-17 V there, which a CPU's last
    # bits change: the file holds 0, and the genuine entries to 12 digits
    from compliantctl.io.gain_numbers import canonical_table
    held = canonical_table({"V1": -0.42073212345678, "V2": 5.88e-17, "V3": -0.42073212345678})
    assert held == {"V1": -0.420732123457, "V2": 0.0, "V3": -0.420732123457}, held
    waist = design(read_design(REPO / "designs" / "waist-lqg.toml"))
    assert waist.gains.trim.commands["V2"] == 0.0, f"waist u0: {dict(waist.gains.trim.commands)}"
    assert abs(waist.gains.trim.commands["V1"]) > 0.1, "the genuine holding voltage stays"
