"""Hostile key files: everything that is not a regular file of at most KEY_FILE_LIMIT bytes
holding a 32-byte key is a bad argument, wherever a key file is read (`fleet keys install
--key-file` and `--current-key-file`, a mission's `[link] signing_key_file` under `fleet run`,
`python -m fakes --signing-key-file`): exit status 2 and one line naming the file, never a
traceback, a hang or the file's content. Before, every bad key file given to `fleet keys
install` exited 3 (vehicles unreachable), a named pipe hung and /dev/zero was a MemoryError.

The commands run as real subprocesses; their time-out only stops a hang from hanging the suite."""

from __future__ import annotations

import base64
import os
import subprocess
import sys
from pathlib import Path

import pytest
from e2e_util import MISSIONS, ROOT, fleet, mission_copy
from hypothesis import given, settings
from hypothesis import strategies as st

from fakes.signing import read_key
from fleet.link.signing import KEY_FILE_LIMIT, KeyFileError, load_key

# Live: real processes or sockets on 127.0.0.1, on their clocks (run one at a time).
pytestmark = pytest.mark.e2e

KEY = bytes(range(100, 132))
HANG_GUARD = 60.0  # wall s: far beyond any answer; reaching it is the hang under test
NOWHERE = "udpout:127.0.0.1:9"  # never reached: a bad key file is refused before the link opens


def hostile(kind: str, folder: Path) -> Path:
    """A bad key file of this kind in `folder` (or a system path)."""
    path = folder / f"{kind.replace(' ', '-')}.key"
    if kind == "named pipe":
        os.mkfifo(path)
    elif kind == "/dev/zero":
        return Path("/dev/zero")
    elif kind == "directory":
        path.mkdir()
    elif kind == "missing":
        pass
    elif kind == "oversize":  # a key, then a megabyte of whitespace
        path.write_text(KEY.hex() + " " * (1 << 20))
    elif kind == "empty":
        path.write_text("")
    elif kind == "binary":
        path.write_bytes(bytes(range(256)) * 4)
    elif kind == "short hex":
        path.write_text(KEY.hex()[:-2] + "\n")
    elif kind == "base64 of 31 bytes":
        path.write_text(base64.b64encode(KEY[:31]).decode() + "\n")
    else:
        raise ValueError(kind)
    return path


KINDS = ["named pipe", "/dev/zero", "directory", "missing", "oversize", "empty", "binary",
         "short hex", "base64 of 31 bytes"]
NOT_FILES = ["named pipe", "/dev/zero", "directory", "oversize"]


def assert_refused(proc: subprocess.CompletedProcess, path: Path) -> None:
    err = proc.stderr.strip()
    assert proc.returncode == 2, (proc.returncode, proc.stdout, proc.stderr)
    assert "Traceback" not in proc.stderr and "\n" not in err, proc.stderr
    assert str(path) in err, err


def good_key(folder: Path) -> Path:
    path = folder / "good.key"
    path.write_text(KEY.hex() + "\n")
    return path


@pytest.mark.parametrize("kind", KINDS)
def test_fleet_keys_install_refuses_a_bad_key_file_as_a_bad_argument(tmp_path, kind):
    path = hostile(kind, tmp_path)
    proc = fleet("keys", "install", "--key-file", str(path), "--timeout", "1", NOWHERE,
                 cwd=tmp_path, timeout=HANG_GUARD)
    assert_refused(proc, path)


@pytest.mark.parametrize("kind", NOT_FILES + ["binary"])
def test_fleet_keys_install_refuses_a_bad_current_key_file_as_a_bad_argument(tmp_path, kind):
    path = hostile(kind, tmp_path)
    proc = fleet("keys", "install", "--key-file", str(good_key(tmp_path)), "--current-key-file",
                 str(path), "--timeout", "1", NOWHERE, cwd=tmp_path, timeout=HANG_GUARD)
    assert_refused(proc, path)


@pytest.mark.parametrize("kind", NOT_FILES + ["binary"])
def test_fleet_run_refuses_a_mission_whose_key_file_is_bad_before_anything_flies(tmp_path, kind):
    path = hostile(kind, tmp_path)
    mission = mission_copy(MISSIONS / "gaussian-5.toml", tmp_path / "keyed.toml",
                           link={"signing_key_file": str(path)})
    proc = fleet("run", str(mission), "--out", str(tmp_path / "runs"), cwd=tmp_path,
                 timeout=HANG_GUARD)
    assert_refused(proc, path)
    assert "signing_key_file" in proc.stderr
    assert not (tmp_path / "runs").exists()


@pytest.mark.parametrize("kind", NOT_FILES + ["binary", "missing"])
def test_the_fakes_refuse_a_bad_key_file_as_a_bad_argument(tmp_path, kind):
    path = hostile(kind, tmp_path)
    proc = subprocess.run([sys.executable, "-m", "fakes", "--vehicles", "1", "--base-port",
                           "9", "--signing-key-file", str(path)], cwd=ROOT,
                          env=dict(os.environ, PYTHONPATH=str(ROOT)), capture_output=True,
                          text=True, timeout=HANG_GUARD)
    err = proc.stderr.strip().splitlines()
    assert proc.returncode == 2 and "Traceback" not in proc.stderr, proc.stderr
    assert str(path) in err[-1], err  # argparse's usage line, then the one error line


@pytest.mark.parametrize("kind", ["named pipe", "oversize"])
def test_the_error_names_what_the_file_is_and_the_size_limit(tmp_path, kind):
    with pytest.raises(KeyFileError) as err:
        load_key(hostile(kind, tmp_path))
    assert f"{KEY_FILE_LIMIT}" in str(err.value)
    assert ("a named pipe" if kind == "named pipe" else "larger than") in str(err.value)


def spaced(text: str, cuts: list[int], spaces: list[str]) -> str:
    for at, space in sorted(zip(cuts, spaces, strict=False), reverse=True):
        at %= len(text) + 1
        text = text[:at] + space + text[at:]
    return text


@settings(max_examples=200, deadline=None)
@given(key=st.binary(min_size=32, max_size=32), form=st.sampled_from(["hex", "HEX", "base64"]),
       cuts=st.lists(st.integers(0, 64), max_size=8),
       spaces=st.lists(st.sampled_from([" ", "\n", "\t", "\r\n"]), max_size=8))
def test_a_key_written_in_any_form_and_spacing_reads_back_alike_in_station_and_fakes(
        tmp_path_factory, key, form, cuts, spaces):
    text = {"hex": key.hex(), "HEX": key.hex().upper(),
            "base64": base64.b64encode(key).decode()}[form]
    path = tmp_path_factory.mktemp("key") / "k"
    path.write_text(spaced(text, cuts, spaces))
    assert load_key(path) == key == read_key(str(path))


@settings(max_examples=300, deadline=None)
@given(content=st.one_of(st.binary(max_size=2 * KEY_FILE_LIMIT),
                         st.text(alphabet="0123456789abcdefABCDEF+/= \n", max_size=120)))
def test_any_content_is_a_key_or_one_line_naming_the_file_and_the_fakes_agree(
        tmp_path_factory, content):
    path = tmp_path_factory.mktemp("key") / "k"
    if isinstance(content, str):
        path.write_text(content)
    else:
        path.write_bytes(content)
    try:
        key = load_key(path)
    except KeyFileError as exc:
        message = str(exc)
        assert message.startswith(str(path)) and "\n" not in message
        with pytest.raises(ValueError):
            read_key(str(path))
        return
    assert len(key) == 32 and read_key(str(path)) == key
