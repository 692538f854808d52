"""Gain files: overwriting keeps the mode and a symbolic link; the digest covers every field."""

from __future__ import annotations

import copy
import json
import os
import stat
from pathlib import Path

import numpy as np
import pytest

from compliantctl.cli.main import main
from compliantctl.designer import design
from compliantctl.errors import GainFileError
from compliantctl.io import gain_file
from compliantctl.io.design_file import read_design
from compliantctl.io.gain_encodings import ENCODERS
from compliantctl.io.gain_file import GAIN_FORMATS, gain_document, load_gains, write_gains

REPO = Path(__file__).resolve().parents[1]
SUFFIX = {"json": ".json", "npz": ".npz", "mat": ".mat", "yaml": ".yaml"}


@pytest.fixture(scope="module")
def waist():
    # the waist: dotted parameter names (nested in MAT), several commands and margins, an empty Ki
    return design(read_design(REPO / "designs" / "waist-lqg.toml"))


def _mode(path: Path) -> int:
    return stat.S_IMODE(os.stat(path).st_mode)


def test_overwrite_keeps_the_mode(waist, tmp_path):
    path = tmp_path / "gains.json"
    path.write_text("previous gain file")
    os.chmod(path, 0o640)
    write_gains(waist.gains, path)
    assert _mode(path) == 0o640, f"overwriting keeps the file's mode, got {oct(_mode(path))} (mkstemp gives 0600)"
    assert load_gains(path).controller.outputs == waist.gains.controller.outputs, "and the new content is there"


def test_new_file_gets_the_umask_default(waist, tmp_path):
    old = os.umask(0o022)
    try:
        write_gains(waist.gains, tmp_path / "new.json")
        os.umask(0o007)
        write_gains(waist.gains, tmp_path / "new2.json")
    finally:
        os.umask(old)
    assert _mode(tmp_path / "new.json") == 0o644, f"0666 & ~022, got {oct(_mode(tmp_path / 'new.json'))}"
    assert _mode(tmp_path / "new2.json") == 0o660, f"0666 & ~007, got {oct(_mode(tmp_path / 'new2.json'))}"


def test_symlink_is_written_through(waist, tmp_path):
    real_dir = tmp_path / "store"
    real_dir.mkdir()
    target = real_dir / "knee-v3.json"
    target.write_text("previous gain file")
    os.chmod(target, 0o664)
    link = tmp_path / "current.json"
    link.symlink_to(Path("store") / "knee-v3.json")
    write_gains(waist.gains, link)
    assert link.is_symlink() and os.readlink(link) == str(Path("store") / "knee-v3.json"), "the link stays a link"
    assert json.loads(target.read_text())["name"] == waist.gains.metadata["name"], "the file it points to is new"
    assert _mode(target) == 0o664, "the target keeps its mode"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["current.json", "store"], "no temporary file beside the link"
    assert sorted(p.name for p in real_dir.iterdir()) == ["knee-v3.json"], "no temporary file beside the target"


def _edited(waist, tmp_path: Path, fmt: str, edit) -> Path:
    """A gain file whose document was edited after its digest was computed (a hand edit)."""
    path = tmp_path / f"edited{SUFFIX[fmt]}"
    doc = copy.deepcopy(gain_document(waist.gains, path))
    edit(doc)
    path.write_bytes(ENCODERS[fmt](doc))
    return path


def _pole(doc):
    doc["closed_loop_poles"]["real"][0] += 1e-3


def _margin(doc):
    cmd = sorted(doc["margins"])[0]
    doc["margins"][cmd]["modulus_margin"] *= 0.5  # finite, unlike a gain margin that may be inf


def _plant_hash(doc):
    doc["plant"]["sha256"] = "0" * 64


def _parameter(doc):
    k = sorted(doc["plant"]["parameters"])[0]
    doc["plant"]["parameters"][k] = float(np.ravel(doc["plant"]["parameters"][k])[0]) * 1.5


EDITS = {"closed-loop-pole": _pole, "margin": _margin, "plant-sha256": _plant_hash, "plant-parameter": _parameter}


@pytest.mark.parametrize("fmt", GAIN_FORMATS)
@pytest.mark.parametrize("what", list(EDITS))
def test_a_hand_edited_field_is_refused(waist, tmp_path, fmt, what):
    path = _edited(waist, tmp_path, fmt, EDITS[what])
    with pytest.raises(GainFileError, match="gains_sha256 does not match the file's content") as info:
        load_gains(path)
    assert str(path) in str(info.value), "the message names the file"


@pytest.mark.parametrize("fmt", GAIN_FORMATS)
def test_unedited_files_load_in_every_encoding(waist, tmp_path, fmt):
    path = _edited(waist, tmp_path, fmt, lambda doc: None)
    loaded = load_gains(path)
    assert np.array_equal(np.sort_complex(loaded.closed_loop_poles), np.sort_complex(waist.gains.closed_loop_poles)), \
        f"{fmt}: the digest of the canonical document is the same after the round trip"


def test_a_file_with_the_earlier_digest_is_refused_clearly(waist, tmp_path):
    def old_rule(doc):
        doc["gains_sha256"] = gain_file._numeric_digest(doc)
    path = _edited(waist, tmp_path, "json", old_rule)
    with pytest.raises(GainFileError, match="earlier rule") as info:
        load_gains(path)
    assert "regenerate it with `compliantctl design`" in str(info.value), "says how to fix it"


def test_gains_show_of_an_edited_pole_exits_2(waist, tmp_path, capsys):
    path = _edited(waist, tmp_path, "json", _pole)
    rc = main(["gains", "show", str(path)])
    err = capsys.readouterr().err
    assert rc == 2 and "gains_sha256" in err and "Traceback" not in err, f"bad input, one clear line: {err}"
