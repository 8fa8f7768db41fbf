import os
import stat

import pytest

from mjfuzzy.errors import ConfigError
from mjfuzzy.output.staging import MARKER, check_dir, staged_dir, staged_file


def _tree(root):
    return sorted(str(p.relative_to(root)) for p in root.rglob("*"))


def test_a_rerun_replaces_the_folder_whole(tmp_path):
    out = tmp_path / "a" / "run"
    with staged_dir(out) as tmp:
        (tmp / "old.txt").write_text("1")
        (tmp / "both.txt").write_text("old")
        assert not out.exists()  # nothing under the final name while writing
    with staged_dir(out) as tmp:
        (tmp / "both.txt").write_text("new")
    assert sorted(p.name for p in out.iterdir()) == [MARKER, "both.txt"]
    assert (out / "both.txt").read_text() == "new"
    assert _tree(tmp_path) == ["a", "a/run", f"a/run/{MARKER}", "a/run/both.txt"]
    mode = stat.S_IMODE(out.stat().st_mode)
    umask = os.umask(0)
    os.umask(umask)
    assert mode == 0o777 & ~umask  # not mkdtemp's private 0700


@pytest.mark.parametrize("exc", [RuntimeError, KeyboardInterrupt])
def test_an_error_or_interrupt_leaves_nothing(tmp_path, exc):
    out = tmp_path / "new" / "deeper" / "run"
    with pytest.raises(exc), staged_dir(out) as tmp:
        (tmp / "half.npz").write_text("partial")
        raise exc
    assert _tree(tmp_path) == []  # the parents it created are gone too
    # an earlier result survives a failed rerun untouched
    with staged_dir(out) as tmp:
        (tmp / "good.txt").write_text("good")
    with pytest.raises(exc), staged_dir(out) as tmp:
        (tmp / "good.txt").write_text("bad")
        raise exc
    assert (out / "good.txt").read_text() == "good"
    assert len(list(out.parent.iterdir())) == 1


def test_a_folder_mjfuzzy_did_not_write_is_never_replaced(tmp_path):
    (tmp_path / "mine.txt").write_text("precious")
    with pytest.raises(ConfigError, match="did not write"):
        check_dir(tmp_path)
    with pytest.raises(ConfigError, match="did not write"), staged_dir(tmp_path):
        pass
    assert (tmp_path / "mine.txt").read_text() == "precious"
    empty = tmp_path / "empty"
    empty.mkdir()
    check_dir(empty)  # an empty folder is fine
    (tmp_path / "file").write_text("")
    with pytest.raises(ConfigError, match="is a file"):
        check_dir(tmp_path / "file")


def test_check_creates_nothing(tmp_path):
    check_dir(tmp_path / "x" / "y")
    assert _tree(tmp_path) == []
    with pytest.raises(ConfigError, match="cannot write"):
        check_dir("/proc/forbidden/out")


def test_staged_file_keeps_the_suffix_and_cleans_up(tmp_path):
    path = tmp_path / "v" / "clip.mp4"
    with staged_file(path) as tmp:
        assert tmp.suffix == ".mp4" and tmp.parent == path.parent and tmp.name.startswith(".")
        tmp.write_bytes(b"done")
    assert path.read_bytes() == b"done" and _tree(tmp_path) == ["v", "v/clip.mp4"]
    with pytest.raises(KeyboardInterrupt), staged_file(path) as tmp:
        tmp.write_bytes(b"half")
        raise KeyboardInterrupt
    assert path.read_bytes() == b"done" and _tree(tmp_path) == ["v", "v/clip.mp4"]
