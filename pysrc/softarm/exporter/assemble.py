"""Assemble one FMU: generated code, runtime, binaries, description, docs, zip."""

from __future__ import annotations

import hashlib
import os
import tempfile
import xml.etree.ElementTree as ET
from pathlib import Path

import casadi

from .. import runtime
from . import build, codegen_c, documentation, model_description, packaging
from .frontend import load
from .ode import ExplicitOde, to_ode
from .variables import fmu_variables

__all__ = ["export_fmu", "fmu_files", "model_identifier"]

_TOKEN_PLACEHOLDER = "{00000000-0000-0000-0000-000000000000}"


def model_identifier(model_name: str) -> str:
    """FMI model identifier of a Modelica class: dots become underscores."""
    return model_name.replace(".", "_")


def _token(parts: list[bytes]) -> str:
    digest = hashlib.sha256(b"\0".join(parts)).hexdigest()
    return "{" + "-".join((digest[:8], digest[8:12], digest[12:16], digest[16:20],
                           digest[20:32])) + "}"


def _build_description(identifier: str, c_files: list[str]) -> bytes:
    root = ET.Element("fmiBuildDescription", fmiVersion="3.0")
    config = ET.SubElement(root, "BuildConfiguration", modelIdentifier=identifier)
    file_set = ET.SubElement(config, "SourceFileSet", language="C99")
    for name in c_files:
        ET.SubElement(file_set, "SourceFile", name=name)
    ET.SubElement(config, "Library", name="m")
    ET.indent(root, space="  ")
    return b'<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(root, encoding="utf-8") + b"\n"


def fmu_files(ode: ExplicitOde, fmi_version: int,
              platforms: tuple[str, ...] = build.PLATFORMS) -> dict[str, bytes]:
    """Every file of the FMU of ``ode``, ``{archive name: content}``.

    Parameters
    ----------
    ode : ExplicitOde
        From :func:`softarm.exporter.ode.to_ode`.
    fmi_version : int
        2 or 3.
    platforms : tuple of str
        Binaries to build (default linux64 and win64).
    """
    if fmi_version not in (2, 3):
        raise ValueError(f"fmi_version must be 2 or 3, not {fmi_version!r}")
    identifier = model_identifier(ode.flat.name)
    variables = fmu_variables(ode)
    functions = codegen_c.model_functions(ode)
    sources = {name: text.encode() for name, text in codegen_c.casadi_sources(functions).items()}
    for path in (runtime.runtime_sources(fmi_version) + runtime.runtime_headers()
                 + runtime.fmi_headers(fmi_version)):
        sources[path.name] = path.read_bytes()
    unsigned = codegen_c.model_c(ode, variables, functions, identifier, _TOKEN_PLACEHOLDER)
    token = _token([f"FMI {fmi_version}".encode(), ode.flat.source_hash.encode(),
                    unsigned.encode()] + [sources[n] for n in sorted(sources)])
    sources["model.c"] = codegen_c.model_c(ode, variables, functions, identifier, token).encode()
    c_files = [p.name for p in runtime.runtime_sources(fmi_version)] + \
        ["model.c", codegen_c.CASADI_FILE + ".c"]
    files = {f"sources/{name}": content for name, content in sources.items()}
    if fmi_version == 3:
        files["sources/buildDescription.xml"] = _build_description(identifier, c_files)
    tools = [f"Front end: pymoca {_version('pymoca')}; code generation: CasADi {casadi.__version__}"]
    for platform in platforms:
        binary = build.compile_binary(sources, c_files, platform, identifier, ode.flat.name)
        folder = build.platform_folder(platform, fmi_version)
        files[f"binaries/{folder}/{identifier}{runtime.binary_suffix(platform)}"] = binary
        tools.append(f"Binaries {folder}: {build.compiler_version(platform)}")
    files["modelDescription.xml"] = model_description.model_description(
        ode, variables, identifier, token, fmi_version, c_files)
    files["documentation/index.html"] = documentation.index_html(
        ode, variables, fmi_version, tools)
    return files


def _version(package: str) -> str:
    from importlib.metadata import version
    return version(package)


def export_fmu(library_dir: os.PathLike | str, model_name: str, out_path: os.PathLike | str,
               fmi_version: int = 2, platforms: tuple[str, ...] = build.PLATFORMS,
               state_events: str = "error") -> Path:
    """Export a Modelica class of a library folder as an FMU.

    Parameters
    ----------
    library_dir : path-like
        The library's top package folder, e.g. ``modelica/SoftArm``.
    model_name : str
        Dotted class name, e.g. ``"SoftArm.Plant"``.
    out_path : path-like
        The ``.fmu`` to write; replaced only once the whole FMU is built.
    fmi_version : int
        2 (FMI 2.0) or 3 (FMI 3.0).
    platforms : tuple of str
        Binaries to include (``"linux64"``, ``"win64"``).
    state_events : {"error", "continuous"}
        Event-generating relations outside ``noEvent``: refuse (default) or
        evaluate without event detection (see
        :func:`softarm.exporter.unsupported.check_supported`).

    Returns
    -------
    pathlib.Path
        ``out_path``.

    Raises
    ------
    ExportError
        If the model is not supported or a build step fails; nothing is written.
    """
    flat = load(Path(library_dir), model_name, state_events=state_events)
    files = fmu_files(to_ode(flat), fmi_version, platforms)
    out_path = Path(out_path)
    out_path.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.NamedTemporaryFile(dir=out_path.parent, suffix=".fmu.tmp",
                                     delete=False) as handle:
        temporary = Path(handle.name)
    try:
        packaging.write_fmu(files, temporary)
        os.replace(temporary, out_path)
    finally:
        temporary.unlink(missing_ok=True)
    return out_path
