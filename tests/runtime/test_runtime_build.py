"""Building the FMI runtime: the helpers the exporter uses, strict C99
warnings, exported symbols (linux64 and the win64 cross build), the model
table check, and valgrind memcheck of C harnesses."""

import re
import shutil
import subprocess
import sys

import pytest
from fmpy.validation import validate_fmu

from softarm import runtime
from support.runtime_fixture.fixture_fmu import (FIXTURE_DIR, LogCollector, build_fmu,  # noqa: F401
                                         compile_binary, fmu2, fmu3, instantiate)


def declared_functions(fmi_version: int) -> set[str]:
    """Every function the official header declares for export."""
    header = runtime.fmi_headers(fmi_version)[0].read_text()
    names = set(re.findall(rf"FMI{fmi_version}_Export\s+fmi{fmi_version}\w+TYPE\s+"
                           rf"(fmi{fmi_version}\w+)\s*;", header))
    assert len(names) == {2: 44, 3: 75}[fmi_version]  # FMI 2.0 and FMI 3.0 API sizes
    return names


# ---- the helpers shared with the exporter ----


@pytest.mark.parametrize("version", [2, 3])
def test_runtime_sources_exist_in_build_order(version):
    sources = runtime.runtime_sources(version)
    assert [p.name for p in sources] == ["instance.c", "variables.c", "solver.c", "snapshot.c",
                                         f"fmi{version}Functions.c"]
    assert all(p.is_file() for p in sources)
    assert all(p.is_file() for p in runtime.runtime_headers())
    assert "model.h" in [p.name for p in runtime.runtime_headers()]
    assert [p.name for p in runtime.fmi_headers(version)][0] == f"fmi{version}Functions.h"


def test_helpers_reject_bad_arguments():
    with pytest.raises(ValueError, match="fmi_version must be 2 or 3"):
        runtime.runtime_sources(1)
    with pytest.raises(ValueError, match="unknown platform 'darwin64'"):
        runtime.compile_flags("darwin64")
    with pytest.raises(ValueError, match="no source files"):
        runtime.build_command("linux64", [], [], "x.so")


def test_compile_flags_per_platform():
    assert runtime.compile_flags("linux64") == ["-std=c99", "-O2", "-shared", "-fPIC",
                                                "-fvisibility=hidden", "-DSOFTARM_GLIBC_BASELINE"]
    assert runtime.compile_flags("x86_64-windows") == ["-std=c99", "-O2", "-shared",
                                                       "-static-libgcc"]
    assert runtime.compiler("win64") == "x86_64-w64-mingw32-gcc"
    assert runtime.binary_suffix("x86_64-linux") == ".so"
    command = runtime.build_command("linux64", ["a.c", "b.c"], ["inc"], "out.so", ["-Wall"])
    assert command == ["gcc", "-std=c99", "-O2", "-shared", "-fPIC", "-fvisibility=hidden",
                       "-DSOFTARM_GLIBC_BASELINE", "-Wall", "-Iinc", "a.c", "b.c", "-o", "out.so", "-lm"]


def test_log_categories_match_the_c_table():
    source = (runtime.RUNTIME_DIR / "instance.c").read_text()
    table = source.split("RT_LOG_CATEGORY_NAMES[LOG_NUM_CATEGORIES] = {")[1].split("};")[0]
    assert re.findall(r'"(\w+)"', table) == [name for name, _ in runtime.LOG_CATEGORIES]


# ---- compiling ----


def needs(tool):
    if shutil.which(tool) is None:
        pytest.skip(f"{tool} is not installed")


@pytest.mark.parametrize("version", [2, 3])
def test_linux_build_is_warning_free_and_exports_exactly_the_fmi_api(version, tmp_path):
    needs("gcc")
    # compile_binary uses -std=c99 -Wall -Wextra -pedantic -Werror and fails
    # on any compiler output.
    binary = compile_binary(version, tmp_path / "RuntimeFixture.so")
    nm = subprocess.run(["nm", "-D", "--defined-only", str(binary)], capture_output=True,
                        text=True, check=True).stdout
    exported = {line.split()[-1] for line in nm.splitlines() if " T " in line}
    assert exported == declared_functions(version)


@pytest.mark.parametrize("version", [2, 3])
def test_win64_cross_build_exports_every_fmi_function(version, tmp_path):
    needs("x86_64-w64-mingw32-gcc")
    dll = compile_binary(version, tmp_path / "RuntimeFixture.dll", platform="win64")
    dump = subprocess.run(["x86_64-w64-mingw32-objdump", "-p", str(dll)], capture_output=True,
                          text=True, check=True).stdout
    table = dump.split("[Ordinal/Name Pointer] Table")[1].split("\n\n")[0]
    exported = set(re.findall(r"\]\s+(\w+)\s*$", table, flags=re.M))
    assert exported == declared_functions(version)  # nothing else (no MODEL_INFO, no helpers)
    imported = set(re.findall(r"DLL Name: (\S+)", dump))
    assert imported <= {"KERNEL32.dll", "msvcrt.dll"}


@pytest.mark.parametrize("version", [2, 3])
def test_fixture_fmus_validate(version, request):
    # Guards the hand-written fixture data the other runtime tests rely on.
    fmu = request.getfixturevalue(f"fmu{version}")
    assert validate_fmu(str(fmu)) == []


# ---- the model table check ----


def test_inconsistent_model_table_fails_instantiation_listing_every_problem(tmp_path):
    needs("gcc")
    fmu = build_fmu(2, tmp_path, model_c=FIXTURE_DIR / "broken_model.c")
    log = LogCollector()
    with pytest.raises(Exception, match="Failed to instantiate"):
        instantiate(fmu, log=log)
    text = log.text()
    assert "a: value reference 3 is not above the previous one 5" in text
    assert "x: a continuous state must be Real" in text
    assert "y: index 4 outside 0..0" in text


# ---- memory: valgrind memcheck on C harnesses ----


@pytest.mark.slow
@pytest.mark.parametrize("version", [2, 3])
def test_c_harness_passes_and_is_valgrind_clean(version, tmp_path):
    needs("gcc")
    harness = compile_binary(version, tmp_path / f"harness_fmi{version}",
                             extra_sources=(FIXTURE_DIR / f"harness_fmi{version}.c",),
                             shared=False)
    plain = subprocess.run([str(harness)], capture_output=True, text=True, timeout=60)
    assert plain.returncode == 0, plain.stdout + plain.stderr
    assert f"fmi{version} harness: 0 failure(s)" in plain.stdout
    if shutil.which("valgrind") is None or not sys.platform.startswith("linux"):
        pytest.skip("valgrind is not installed")
    checked = subprocess.run(
        ["valgrind", "-q", "--error-exitcode=99", "--leak-check=full",
         "--errors-for-leak-kinds=all", str(harness)],
        capture_output=True, text=True, timeout=300)
    assert checked.returncode == 0, checked.stdout + checked.stderr
    assert checked.stderr == ""  # valgrind -q prints only problems
