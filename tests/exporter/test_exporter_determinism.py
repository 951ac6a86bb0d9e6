"""The same inputs give byte-identical FMUs, in separate processes too."""

import os
import subprocess
import sys
import zipfile

import pytest

from support.exporter_models import MINILIB, pymoca_cache  # noqa: F401  (autouse fixture)
from softarm.exporter.packaging import read_fmu, write_fmu

_EXPORT = ("import sys; from softarm.exporter import export_fmu; "
           "export_fmu(sys.argv[1], 'MiniLib.Oscillator', sys.argv[2], int(sys.argv[3]))")


def _export_in_process(tmp_path, name, version, hash_seed):
    target = tmp_path / name
    env = dict(os.environ, PYTHONHASHSEED=str(hash_seed))
    subprocess.run([sys.executable, "-c", _EXPORT, str(MINILIB), str(target), str(version)],
                   check=True, env=env, cwd=tmp_path)
    return target


@pytest.mark.slow
@pytest.mark.parametrize("version", [2, 3])
def test_two_builds_are_byte_identical(tmp_path, version):
    # Different hash seeds change every set/dict order in pymoca and in the
    # exporter; linux64 and win64 binaries are both in the comparison.
    first = _export_in_process(tmp_path, "a.fmu", version, 1)
    second = _export_in_process(tmp_path, "b.fmu", version, 2)
    differing = [n for n, c in read_fmu(first).items() if read_fmu(second).get(n) != c]
    assert differing == []
    assert first.read_bytes() == second.read_bytes()
    names = zipfile.ZipFile(first).namelist()
    assert any(n.endswith(".dll") for n in names) and any(n.endswith(".so") for n in names)


def test_archive_is_normalised(tmp_path):
    path = write_fmu({"b.txt": b"2", "a/c.txt": b"1", "modelDescription.xml": b"<x/>"},
                     tmp_path / "t.fmu")
    with zipfile.ZipFile(path) as archive:
        infos = archive.infolist()
    assert [i.filename for i in infos] == ["a/c.txt", "b.txt", "modelDescription.xml"]
    assert {i.date_time for i in infos} == {(1980, 1, 1, 0, 0, 0)}
    assert {i.external_attr >> 16 for i in infos} == {0o100644}
    assert {i.compress_type for i in infos} == {zipfile.ZIP_DEFLATED}
    again = write_fmu({"modelDescription.xml": b"<x/>", "b.txt": b"2", "a/c.txt": b"1"},
                      tmp_path / "u.fmu")
    assert again.read_bytes() == path.read_bytes()


@pytest.mark.parametrize("name", ["/abs.txt", "../up.txt", "a\\b.txt"])
def test_archive_refuses_unsafe_names(tmp_path, name):
    with pytest.raises(ValueError):
        write_fmu({name: b""}, tmp_path / "t.fmu")
