"""The committed binaries load on old systems: the linux64 .so needs no glibc
symbol version above the manylinux2014 baseline (GLIBC_2.17), the win64 DLL
imports only KERNEL32 and msvcrt.

The version needs and the imports are read from the files themselves (ELF
``.gnu.version_r`` and the PE import directory, parsed here, so the check
needs no binutils); where binutils are installed the same lists are read
with objdump as a cross-check of the parsers.
"""

import re
import shutil
import struct
import subprocess

import pytest

from support.fmu_harness.cosim import binary, unzipped

BASELINE = (2, 17)
"""manylinux2014: glibc 2.17 (CentOS 7)."""

ALLOWED_DLLS = {"kernel32.dll", "msvcrt.dll"}


def _cstring(data, offset):
    return data[offset:data.index(b"\0", offset)].decode()


def elf_version_needs(data):
    """``{library: {version names}}`` from an ELF64 little-endian file's
    SHT_GNU_verneed section (the symbol versions the loader must find)."""
    assert data[:4] == b"\x7fELF" and data[4] == 2 and data[5] == 1, "not an ELF64 LE file"
    shoff, = struct.unpack_from("<Q", data, 0x28)
    shentsize, shnum = struct.unpack_from("<HH", data, 0x3A)
    sections = [struct.unpack_from("<IIQQQQIIQQ", data, shoff + i * shentsize)
                for i in range(shnum)]
    needs = {}
    for _name, sh_type, _flags, _addr, offset, _size, link, info, _align, _ent in sections:
        if sh_type != 0x6FFFFFFE:  # SHT_GNU_verneed
            continue
        strtab = sections[link][4]
        entry = offset
        for _ in range(info):  # sh_info = number of Verneed entries
            _version, count, file_, aux, next_ = struct.unpack_from("<HHIII", data, entry)
            library = _cstring(data, strtab + file_)
            at = entry + aux
            for _ in range(count):
                _hash, _flags2, _other, name, next_aux = struct.unpack_from("<IHHII", data, at)
                needs.setdefault(library, set()).add(_cstring(data, strtab + name))
                at += next_aux
            entry += next_
    return needs


def pe_imported_dlls(data):
    """Names of the DLLs in a PE32+ file's import directory."""
    pe = struct.unpack_from("<I", data, 0x3C)[0]
    assert data[pe:pe + 4] == b"PE\0\0", "not a PE file"
    sections_count, = struct.unpack_from("<H", data, pe + 6)
    optional_size, = struct.unpack_from("<H", data, pe + 20)
    optional = pe + 24
    assert struct.unpack_from("<H", data, optional)[0] == 0x20B, "not PE32+"
    import_rva, _ = struct.unpack_from("<II", data, optional + 112 + 8)  # data directory 1
    sections = [struct.unpack_from("<8sIIII", data, optional + optional_size + 40 * i)
                for i in range(sections_count)]

    def offset(rva):
        for _name, vsize, vaddr, rawsize, rawptr in sections:
            if vaddr <= rva < vaddr + max(vsize, rawsize):
                return rva - vaddr + rawptr
        raise AssertionError(f"RVA {rva:#x} is in no section")
    names, at = [], offset(import_rva)
    while True:
        lookup, _time, _chain, name_rva, thunk = struct.unpack_from("<IIIII", data, at)
        if not (lookup or name_rva or thunk):
            return names
        names.append(_cstring(data, offset(name_rva)))
        at += 20


def _version_tuple(name):
    return tuple(int(part) for part in name.split("_", 1)[1].split("."))


@pytest.mark.parametrize("version", [2, 3])
def test_linux_binary_needs_nothing_above_glibc_2_17(version):
    data = binary(version, "linux", unzipped(version)).read_bytes()
    needs = elf_version_needs(data)
    glibc = {name for names in needs.values() for name in names if name.startswith("GLIBC_")}
    assert glibc, "the parser found no GLIBC version needs at all"
    too_new = sorted(n for n in glibc if _version_tuple(n) > BASELINE)
    assert not too_new, f"symbol versions above GLIBC_2.17: {too_new}"
    assert set(needs) <= {"libc.so.6", "libm.so.6"}, sorted(needs)


@pytest.mark.parametrize("version", [2, 3])
def test_linux_version_needs_agree_with_objdump(version):
    if shutil.which("objdump") is None:
        pytest.skip("binutils (objdump) not installed: the parser is not cross-checked")
    path = binary(version, "linux", unzipped(version))
    text = subprocess.run(["objdump", "-T", str(path)], capture_output=True, text=True,
                          check=True).stdout
    from_objdump = set(re.findall(r"\((GLIBC_[0-9.]+)\)", text))
    ours = {n for names in elf_version_needs(path.read_bytes()).values() for n in names}
    assert from_objdump == ours


def test_elf_parser_sees_a_version_above_the_baseline(tmp_path):
    """The check can fail: a library calling pow without the baseline header
    needs GLIBC_2.29 on a glibc >= 2.29 build machine."""
    if shutil.which("gcc") is None:
        pytest.skip("gcc not installed")
    source = tmp_path / "p.c"
    source.write_text("#include <math.h>\ndouble f(double x, double y) { return pow(x, y); }\n")
    library = tmp_path / "p.so"
    subprocess.run(["gcc", "-O2", "-shared", "-fPIC", str(source), "-o", str(library), "-lm"],
                   check=True)
    glibc = {n for names in elf_version_needs(library.read_bytes()).values() for n in names}
    newest = max(glibc, key=_version_tuple)
    libc = subprocess.run(["ldd", "--version"], capture_output=True, text=True).stdout
    match = re.search(r"(\d+)\.(\d+)\s*$", libc.splitlines()[0]) if libc else None
    if match is None or (int(match[1]), int(match[2])) < (2, 29):
        pytest.skip("the build machine's glibc is older than 2.29")
    assert _version_tuple(newest) >= (2, 29), newest


@pytest.mark.parametrize("version", [2, 3])
def test_windows_dll_imports_only_kernel32_and_msvcrt(version):
    data = binary(version, "windows", unzipped(version)).read_bytes()
    dlls = {name.lower() for name in pe_imported_dlls(data)}
    assert dlls == ALLOWED_DLLS, sorted(dlls)


@pytest.mark.parametrize("version", [2, 3])
def test_windows_imports_agree_with_objdump(version):
    tool = shutil.which("x86_64-w64-mingw32-objdump") or shutil.which("objdump")
    if tool is None:
        pytest.skip("binutils (objdump) not installed: the parser is not cross-checked")
    path = binary(version, "windows", unzipped(version))
    text = subprocess.run([tool, "-p", str(path)], capture_output=True, text=True).stdout
    if "DLL Name" not in text:
        pytest.skip(f"{tool} does not read PE files")
    from_objdump = {n.lower() for n in re.findall(r"DLL Name: (\S+)", text)}
    assert from_objdump == {n.lower() for n in pe_imported_dlls(path.read_bytes())}
