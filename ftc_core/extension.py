"""A robot's CPython extension: its C source, written from manifest.json, and loading it.

The source is the robot's header, ftc_core/extension.c (argument checking, the calls, the
Function type), and one table entry per function of the manifest.  ftc_core.build compiles
it with the generated C into the robot's cached shared library, so a call from Python goes
straight to the C: no ctypes, no Python-level argument handling.
"""
from __future__ import annotations

import importlib.machinery
import importlib.util
import json
from pathlib import Path

BODY = tuple(Path(__file__).with_name(name) for name in ("extension_ports.c", "extension.c"))   # in order


def module_name(robot: str) -> str:
    return f"_ftc_{robot}"


def c_string(text: str) -> str:
    """A C string literal of `text`, UTF-8, every byte outside printable ASCII escaped."""
    out = []
    for byte in text.encode():
        char = chr(byte)
        if char in '"\\':
            out.append("\\" + char)
        elif 32 <= byte < 127:
            out.append(char)
        else:
            out.append(f"\\{byte:03o}")
    return '"' + "".join(out) + '"'


def _ports(name: str, ports: list[dict], inputs: bool) -> str:
    rows = [f"  {{{c_string(p['name'])}, {p['shape'][0]}, {p['shape'][1]}, "
            f"{int(inputs and not p.get('nonfinite_ok', False))}}}," for p in ports]
    return f"static const ftc_port {name}[] = {{\n" + "\n".join(rows) + "\n};\n"


def source(manifest: dict, header: str) -> str:
    """The extension's C source for `manifest` (the robot's generated header is `header`)."""
    robot, functions = manifest["robot"], manifest["functions"]
    work = {key: max(f["work"][key] for f in functions.values()) for key in ("arg", "res", "iw", "w")}
    ins = [max(len(f["inputs"]), 1) for f in functions.values()]
    outs = [max(len(f["outputs"]), 1) for f in functions.values()]
    parts = [
        f"/* {robot}: CPython extension over the generated functions, written by ftc_core/extension.py\n"
        " * from manifest.json.  Not a generated/ file: rebuilt with the library when either changes. */\n",
        f'#include "{header}"\n',
        f"#define FTC_ARG_MAX {max(work['arg'], *ins)}\n#define FTC_RES_MAX {max(work['res'], *outs)}\n"
        f"#define FTC_IW_MAX {work['iw']}\n#define FTC_W_MAX {work['w']}\n",
        *(part.read_text() for part in BODY),
        "\n/* --- this robot's functions, from manifest.json --- */\n",
    ]
    specs = []
    for name, entry in functions.items():
        parts.append(_ports(f"{name}_in", entry["inputs"], True))
        parts.append(_ports(f"{name}_out", entry["outputs"], False))
        specs.append(f"  {{{c_string(name)}, {c_string(entry['doc'])}, {name}, {len(entry['inputs'])}, "
                     f"{len(entry['outputs'])}, {name}_in, {name}_out}},")
    module = module_name(robot)
    parts.append("static const ftc_spec specs[] = {\n" + "\n".join(specs) + "\n};\n\n")
    parts.append(
        f"static PyModuleDef module_def = {{PyModuleDef_HEAD_INIT, {c_string(module)}, "
        f"{c_string(f'The generated functions of {robot}.')}, -1, NULL, NULL, NULL, NULL, NULL}};\n\n"
        f"PyMODINIT_FUNC PyInit_{module}(void) {{\n"
        f"  return make_module(&module_def, specs, {len(specs)}, {len(robot) + 1});\n}}\n")
    return "".join(parts)


def folder_source(folder: Path) -> str:
    """source() for a generated folder."""
    manifest = json.loads((Path(folder) / "manifest.json").read_text())
    return source(manifest, f"{manifest['robot']}.h")


def load(library: Path, robot: str):
    """The extension module inside a compiled library (ftc_core.build.shared_library)."""
    name = module_name(robot)
    loader = importlib.machinery.ExtensionFileLoader(name, str(library))
    spec = importlib.util.spec_from_file_location(name, str(library), loader=loader)
    module = importlib.util.module_from_spec(spec)
    loader.exec_module(module)
    return module
