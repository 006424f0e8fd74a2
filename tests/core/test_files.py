import os
import stat

from deskorg.core.files import atomic_write_bytes, atomic_write_text


def test_atomic_write_creates_parents_and_normal_permissions(tmp_path):
    p = tmp_path / "a" / "b" / "x.txt"
    atomic_write_text(p, "hello")
    assert p.read_text() == "hello"
    umask = os.umask(0)
    os.umask(umask)
    assert stat.S_IMODE(p.stat().st_mode) == 0o666 & ~umask


def test_atomic_write_bytes_replaces(tmp_path):
    p = tmp_path / "x.bin"
    atomic_write_bytes(p, b"1")
    atomic_write_bytes(p, b"22")
    assert p.read_bytes() == b"22"


def test_an_unwritable_output_is_named_not_its_temporary_file(tmp_path):
    import pytest

    blocker = tmp_path / "file"
    blocker.write_text("x")  # a file where a directory would have to be
    target = blocker / "out.txt"
    with pytest.raises(OSError) as e:
        atomic_write_text(target, "hello")
    assert e.value.filename == str(target)
    assert [p.name for p in tmp_path.iterdir()] == ["file"]
