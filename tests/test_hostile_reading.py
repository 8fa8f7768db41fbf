"""Issue 31: input paths that are not files, and TOML nested past the parser's depth.

A FIFO given as a scenario, sweep or MJCF path blocked forever on ``open`` (nobody
writes to it); a device (``/dev/zero``) was read until memory ran out; a file of
thousands of nested arrays raised a RecursionError with a 3000-line traceback. Each is
now one line naming the path and what it is, exit 2, within the subprocess timeout.
"""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

from mjfuzzy.errors import ConfigError, ModelError, parse_toml, read_text_file
from mjfuzzy.plants.mjcf import load_model

CLI = [sys.executable, "-m", "mjfuzzy.cli"]


def _one_line(args, cwd) -> str:
    r = subprocess.run([*CLI, *map(str, args)], capture_output=True, text=True, cwd=cwd,
                       timeout=120)  # a FIFO opened for reading would block past this
    lines = r.stderr.strip().splitlines()
    assert r.returncode == 2 and len(lines) == 1, r.stderr[-2000:]
    return lines[0]


@pytest.fixture
def fifo(tmp_path):
    path = tmp_path / "spec.toml"
    os.mkfifo(path)
    return path


@pytest.mark.parametrize("command,what", [
    (["run"], "scenario file"),
    (["check"], "scenario file"),
    (["sweep"], "sweep file"),
])
def test_a_fifo_as_the_input_file_is_refused_without_blocking(tmp_path, fifo, command, what):
    line = _one_line([*command, fifo, *(["--out", "o"] if command == ["sweep"] else [])],
                     tmp_path)
    assert f"{what} {fifo} is a FIFO (named pipe), not a file" in line
    assert not (tmp_path / "o").exists()


def test_a_fifo_as_the_mjcf_model_is_refused_without_blocking(tmp_path, fifo):
    with pytest.raises(ModelError, match="is a FIFO .named pipe., not a file"):
        load_model(fifo)
    line = _one_line(["init", fifo, "--out", "s.toml"], tmp_path)
    assert "FIFO" in line and not (tmp_path / "s.toml").exists()


@pytest.mark.parametrize("device,kind", [("/dev/zero", "a device"), ("/dev/null", "a device")])
def test_a_device_is_not_read(device, kind):
    if not os.path.exists(device):
        pytest.skip(f"{device} is missing here")
    with pytest.raises(ConfigError, match=f"{device} is {kind}, not a file"):
        read_text_file(device, "scenario file")


def test_a_regular_file_and_a_folder_read_as_before(tmp_path):
    (tmp_path / "a.toml").write_text("x = 1\n")
    assert read_text_file(tmp_path / "a.toml", "scenario file") == "x = 1\n"
    with pytest.raises(ConfigError, match="is a folder; give the file"):
        read_text_file(tmp_path, "scenario file")


@pytest.mark.parametrize("depth", [3000, 100_000])
def test_toml_nested_past_the_parsers_depth_is_one_error(depth):
    text = "a = " + "[" * depth + "]" * depth
    with pytest.raises(ConfigError, match="thousands of levels deep"):
        parse_toml(text, "scenario file", "x.toml")


def test_toml_nesting_a_matrix_needs_is_read():
    assert parse_toml("A = [[1, 2], [3, 4]]\n[a.b.c]\nd = 1", "f", "x")["A"][1] == [3, 4]


@pytest.mark.parametrize("command", ["run", "sweep"])
def test_deep_toml_from_the_cli_is_one_line(tmp_path, command):
    (tmp_path / "deep.toml").write_text("a = " + "[" * 5000 + "]" * 5000 + "\n")
    line = _one_line([command, "deep.toml", *(["--out", "o"] if command == "sweep" else [])],
                     tmp_path)
    assert "deep.toml nests arrays or tables thousands of levels deep" in line
