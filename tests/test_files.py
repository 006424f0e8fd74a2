import os
import stat

from deskorg.files import atomic_write_bytes, atomic_write_text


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
