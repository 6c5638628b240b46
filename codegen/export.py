"""The one exporter: Programs -> CSE'd CasADi functions -> C99 files and a manifest.

SymPy trees are translated by a memoised walk (each SymPy node becomes one SX node,
never a tree copy), every Function is built with CasADi's `cse` option, and the C is
written through CodeGenerator (casadi_int = int, no <math.h> from CasADi: the file
includes it itself so that a float build can swap the header).
Output for robot <r>, in generated/<r>/:
  <r>.h          the one header firmware includes (prototypes, sizes, work-buffer macros)
  <r>_<fn>.c     one translation unit per model function <r>_<fn> (mass_matrix, ...,
                 ftc_tick), each written by its own CodeGenerator and complete in itself
                 (CasADi's helpers prefixed <r>_<fn>_), so gcc compiles them in parallel and a
                 firmware links only the ones it calls
  <r>_rb_<fn>.c  one per shared recursion that the model functions call (Program.call; only
                 6-7 joint arms have them): its function alone, declared by each caller
  <r>_sim.c      loops for simulation hosts: rollout and batch evaluation
  <r>_init.c     the controller's and the tick's start values, from their declared layouts
                 (c_init.py): <r>_controller_init, <r>_ftc_tick_init
  manifest.json  every function's inputs/outputs, shapes, units; source hash
"""
from __future__ import annotations

import hashlib
import json
import re
import tempfile
from pathlib import Path

import casadi as ca
import sympy as sp
from sympy.functions.elementary.piecewise import ExprCondPair

from . import c_init, c_math, c_schedule, c_sim
from .program import Call, Program
from .progress import Progress, stage

_UNARY = {sp.sin: ca.sin, sp.cos: ca.cos, sp.exp: ca.exp, sp.Abs: ca.fabs, sp.floor: ca.floor,
          sp.sign: ca.sign, sp.tanh: ca.tanh, sp.sqrt: ca.sqrt}


class SxTranslator:
    """SymPy -> CasADi SX, memoised on SymPy nodes."""

    def __init__(self, env: dict[sp.Symbol, ca.SX]):
        self.memo: dict[sp.Basic, ca.SX] = dict(env)

    def __call__(self, expr: sp.Basic) -> ca.SX:
        stack = [expr]
        while stack:                       # iterative post-order: deep trees do not recurse
            node = stack[-1]
            if node in self.memo:
                stack.pop()
                continue
            pending = [a for a in node.args if a not in self.memo]
            if pending and not node.is_Number:
                stack.extend(pending)
                continue
            stack.pop()
            self.memo[node] = self._node(node, [self.memo[a] for a in node.args]
                                         if not node.is_Number else [])
        return self.memo[expr]

    def _node(self, node: sp.Basic, args: list[ca.SX]) -> ca.SX:
        if node.is_Rational:
            return ca.SX(int(node.p) / int(node.q))
        if node.is_Float:
            return ca.SX(float(node))
        if node.is_Symbol:
            raise KeyError(f"free symbol {node} in an exported expression")
        if node.is_Add:
            return _fold(args, lambda a, b: a + b)
        if node.is_Mul:
            return _fold(args, lambda a, b: a * b)
        if node.is_Pow:
            return _power(args[0], node.exp)
        if node.func in _UNARY:
            return _UNARY[node.func](args[0])
        if isinstance(node, sp.Max):      # one SX op; its C is a select (select_min_max), not libm's
            return _fold(args, ca.fmax)
        if isinstance(node, sp.Min):
            return _fold(args, ca.fmin)
        if isinstance(node, sp.Piecewise) and len(node.args) == 2 and node.args[1].cond == sp.true \
                and {node.args[0].expr, node.args[1].expr} == {sp.Integer(0), sp.Integer(1)}:
            test = args[0][1]                      # a 0/1 flag is the comparison itself
            return test if node.args[0].expr == 1 else 1 - test
        if isinstance(node, sp.Piecewise):          # args: (value, condition) pairs
            result = ca.SX.nan()
            for pair_sx, pair in reversed(list(zip(args, node.args))):
                value, test = pair_sx[0], pair_sx[1]
                result = value if pair.cond == sp.true else ca.if_else(test, value, result)
            return result
        if isinstance(node, ExprCondPair):
            return ca.vertcat(args[0], args[1])
        if node == sp.true:
            return ca.SX(1)
        if node == sp.false:
            return ca.SX(0)
        if isinstance(node, sp.ITE):
            return ca.if_else(args[0], args[1], args[2])
        if isinstance(node, sp.And):
            return _fold(args, ca.logic_and)
        if isinstance(node, sp.Or):
            return _fold(args, ca.logic_or)
        if isinstance(node, sp.Not):
            return ca.logic_not(args[0])
        if isinstance(node, sp.StrictLessThan):
            return args[0] < args[1]
        if isinstance(node, sp.LessThan):
            return args[0] <= args[1]
        if isinstance(node, sp.StrictGreaterThan):
            return args[0] > args[1]
        if isinstance(node, sp.GreaterThan):
            return args[0] >= args[1]
        raise NotImplementedError(f"no CasADi translation for {node.func}")


def _fold(args, op):
    out = args[0]
    for a in args[1:]:
        out = op(out, a)
    return out


def _power(base: ca.SX, exponent: sp.Expr) -> ca.SX:
    if exponent.is_Integer:
        k = int(exponent)
        if k < 0:
            return 1 / _power(base, -exponent)
        out, square = None, base
        while k:                                       # binary powering: x^2 is x*x
            if k & 1:
                out = square if out is None else out * square
            k >>= 1
            if k:
                square = square * square
        return out if out is not None else ca.SX(1)
    if exponent == sp.Rational(1, 2):
        return ca.sqrt(base)
    return ca.power(base, float(exponent))


def to_casadi(prog: Program, prefix: str, callees: dict | None = None) -> ca.Function:
    """The Program as one CasADi Function named <prefix>_<program name>.  Each program it calls
    becomes a Function of its own, never inlined, built on first use and kept in `callees`
    (program name -> (program, Function)), so that every caller calls the same one."""
    callees = {} if callees is None else callees
    inputs = [ca.SX.sym(p.name, p.shape[0] * p.shape[1]) for p in prog.inputs]
    env = {}
    for port, sx in zip(prog.inputs, inputs):
        env.update(zip(list(port.value), ca.vertsplit(sx)))
    tr = SxTranslator(env)
    assigned = set()
    for target, expr in prog.assignments:
        if isinstance(expr, Call):
            callee = _callee(expr.callee, prefix, callees)
            outs = callee.call([ca.vertcat(*[tr(e) for e in arg]) for arg in expr.args])
            tr.memo.update(zip(target, [x for out in outs for x in ca.vertsplit(out)]))
            continue
        value = tr(expr)
        if target in assigned:    # reassigned (trig of a new pose): composite nodes mean anew
            tr.memo = {k: v for k, v in tr.memo.items() if k.is_Symbol}
        assigned.add(target)
        tr.memo[target] = value
    outputs = [ca.vertcat(*[tr(e) for e in p.value]) for p in prog.outputs]  # row-major
    out_names = [p.name for p in prog.outputs]
    in_names = [p.name for p in prog.inputs]
    options = {"cse": True, "never_inline": True} if prog.name in callees else {"cse": True}
    return ca.Function(f"{prefix}_{prog.name}", inputs, outputs, in_names, out_names, options)


def _callee(prog: Program, prefix: str, callees: dict) -> ca.Function:
    if prog.name not in callees:
        callees[prog.name] = (prog, None)                 # marks it a callee while it is built
        callees[prog.name] = (prog, to_casadi(prog, prefix, callees))
    known, function = callees[prog.name]
    if known is not prog:
        raise ValueError(f"two different called programs are named {prog.name}")
    return function


GENERATED_MARK = "generated by ftc codegen"


def _banner(meta: dict) -> str:
    return (f"/* {meta['robot']}: {GENERATED_MARK} {meta['generator']['ftc_codegen']} "
            f"(SymPy {meta['generator']['sympy']}, CasADi {meta['generator']['casadi']})\n"
            f" * from {meta['source']} (sha256 {meta['source_sha256']}).\n"
            " * Do not edit: change codegen/ or the robot file and run `make codegen`. */\n")


def _c_array(values) -> str:
    return "{" + ", ".join(repr(float(v)) for v in values) + "}"


def _header(prefix: str, casadi_header: str, meta: dict, functions: list[ca.Function]) -> str:
    up = prefix.upper()
    joints = meta["joints"]
    sizes = {k: max(getattr(f, f"sz_{k}")() for f in functions) for k in ("arg", "res", "iw", "w")}
    lines = [f"#ifndef {up}_H", f"#define {up}_H", "",
             f"#define {up}_NQ {meta['nq']}  /* joints */",
             f"#define {up}_NX {meta['nx']}  /* plant state [q, qd, z] */",
             f"#define {up}_NZ {meta['nz']}  /* friction states z, joint after joint */",
             f"#define {up}_PLANT_SUBSTEPS {meta['plant']['substeps']}",
             f"/* initialisers, one value per joint in order {', '.join(j['name'] for j in joints)} */"]
    for key in ("q_min", "q_max", "qd_max", "tau_max"):
        lines.append(f"#define {up}_{key.upper()} {_c_array(j[key] for j in joints)}")
    if "controller" in meta:
        ctrl = meta["controller"]
        lines += [f"#define {up}_NC {ctrl['state_size']}  /* controller state {ctrl['state']} */",
                  *c_init.header_offsets(prefix, ctrl["state_layout"]),
                  f"#define {up}_ND {ctrl['diag_size']}  /* controller diagnostics [{', '.join(ctrl['diag'])}] */",
                  f"#define {up}_NP {ctrl['param_count']}  /* controller parameters; offsets: */"]
        lines += [f"#define {up}_P_{e['name'].upper()} {e['offset']}  /* {e['size']} x {e['unit']}: {e['doc']} */"
                  for e in ctrl["params"]]
        tick = ctrl["tick"]
        lines += [f"#define {up}_NS {tick['state_size']}  /* ftc_tick state; offsets: */"]
        lines += [f"#define {up}_S_{e['name'].upper()} {e['offset']}  /* {e['size']} x {e['unit']} */"
                  for e in tick["state"]]
        lines += [f"#define {up}_NDT {tick['diag_size']}  /* ftc_tick diagnostics, {up}_NQ each: "
                  f"{', '.join(tick['diag'])} */"]
        lines += [f"#define {up}_DT_{name.upper()} ({k} * {up}_NQ)  /* diagnostics offset of {name} */"
                  for k, name in enumerate(tick["diag"])]
        lines += [f"#define {up}_NPT {tick['param_count']}  /* ftc_tick parameters: the controller's, then: */"]
        lines += [f"#define {up}_PT_{e['name'].upper()} {e['offset']}  /* {e['size']} x {e['unit']}: {e['doc']} */"
                  for e in tick["params"][len(ctrl["params"]):]]
    lines.append("/* work sizes large enough for every function of this file */")
    lines += [f"#define {up}_SZ_{k.upper()}_MAX {v}" for k, v in sizes.items()]
    lines += ["", casadi_header.strip(), "",
              "#ifdef __cplusplus", 'extern "C" {', "#endif",
              *c_sim.prototypes(prefix, functions), *c_init.prototypes(prefix, meta)]
    lines += ["#ifdef __cplusplus", "}", "#endif", "", f"#endif /* {up}_H */", ""]
    return "\n".join(lines)


def _port_entries(ports) -> list[dict]:
    return [{"name": p.name, "shape": list(p.shape), "unit": p.unit, "doc": p.doc,
             **({"nonfinite_ok": True} if p.nonfinite_ok else {})} for p in ports]


def casadi_c(function: ca.Function) -> tuple[str, str]:
    """CasADi's C and header of one function, from a CodeGenerator of its own name (so its
    static helpers and sparsity tables are prefixed <function>_ and link beside the others)."""
    gen = ca.CodeGenerator(function.name(), {"casadi_int": "int", "with_header": True,
                                             "include_math": False})
    gen.add(function)
    with tempfile.TemporaryDirectory() as tmp:
        gen.generate(tmp + "/")
        return tuple((Path(tmp) / f"{function.name()}{ext}").read_text() for ext in (".c", ".h"))


def joined_header(headers: list[tuple[str, str]]) -> str:
    """One CasADi header from per-function ones (function name, header): the first one's
    preamble, each one's prototypes and size macros, the first one's end."""
    end = '#ifdef __cplusplus\n} /* extern "C" */'
    first_name, first = headers[0]
    parts = [first[:first.index(f"int {first_name}(")]]
    for name, text in headers:
        parts.append(text[text.index(f"int {name}("):text.index(end)])
    return "".join(parts) + first[first.index(end):]


_STATIC_COPY = re.compile(
    r"/\* (?P<name>\w+):\([^\n]*\*/\n"
    r"static int (?P<fn>casadi_f\d+)\(const casadi_real\*\* arg, casadi_real\*\* res, "
    r"casadi_int\* iw, casadi_real\* w, int mem\) \{\n.*?\n\}\n", re.S)


def link_calls(c_code: str, shared: set[str]) -> str:
    """CasADi's C of one function with each called shared function's static copy (CasADi writes
    the callee's body into every caller's file) replaced by a declaration of the one shared
    function of that name, which its own translation unit defines with the same body."""
    renames = {}

    def declaration(match: re.Match) -> str:
        if match.group("name") not in shared:
            return match.group(0)
        renames[match.group("fn")] = match.group("name")
        return (f"/* {match.group('name')}: in {match.group('name')}.c */\n"
                f"int {match.group('name')}(const casadi_real** arg, casadi_real** res, casadi_int* iw, "
                "casadi_real* w, int mem);\n")

    code = _STATIC_COPY.sub(declaration, c_code)
    for fn, name in renames.items():
        define = f"#define {fn} CASADI_PREFIX({fn[len('casadi_'):]})\n"
        if define not in code:
            raise RuntimeError(f"CasADi's C changed shape: no '{define.strip()}' for {name}")
        code = code.replace(define, f"#define {fn} {name}\n")
    return code


def internal_c(c_code: str, name: str) -> str:
    """CasADi's C of a shared function with only what its callers use: the function itself.
    Its metadata entry points (sizes, names, sparsity, memory: what the fuzzer and the bench
    driver read of a public function) and the sparsity tables only they read are left out."""
    config = re.compile(r"/\* Configuration this file was compiled with \*/\n.*?_casadi_real_size\(void\)[^\n]*\n", re.S)
    tables = re.compile(r"^static const casadi_int casadi_s\d+\[\d+\] = \{[^}]*\};\n", re.M)
    tail = re.compile(r"CASADI_SYMBOL_EXPORT int " + name + r"_checkout\(void\).*?(?=#ifdef __cplusplus\n\} /\* extern)", re.S)
    out = c_code
    for pattern in (config, tail):
        out, count = pattern.subn("", out)
        if count != 1:
            raise RuntimeError(f"CasADi's C of {name} changed shape ({pattern.pattern[:40]}...)")
    return tables.sub("", out)


_BODY = re.compile(r"(static int casadi_f\d+\(const casadi_real\*\* arg, casadi_real\*\* res, "
                   r"casadi_int\* iw, casadi_real\* w, int mem\) \{\n)(.*?\n)(\}\n)", re.S)
_READ = re.compile(r"arg\[(\d+)\]\? arg\[\1\]\[(\d+)\] : 0")
_WRITE = re.compile(r"if \(res\[(\d+)\]!=0\) res\[\1\]\[")


_MIN_MAX = re.compile(r"(casadi_real casadi_fm(?:ax|in)\(casadi_real x, casadi_real y\) \{\n)"
                      r"/\* Pre-c99 compatibility \*/\n#if __STDC_VERSION__ < 199901L\n"
                      r"(  return x[<>]y \? x : y;\n)#else\n  return fm(?:ax|in)\(x, y\);\n#endif\n\}\n")


def select_min_max(c_code: str) -> str:
    """CasADi's C with its fmax and fmin helpers as the selects `x>y ? x : y` and `x<y ? x : y`
    in every C standard (CasADi calls libm's fmax in C99, a call on x86 and on the Cortex-M4F).
    The select is what the SymPy Max and Min mean here: a NaN in either operand gives y, as the
    if_else(a > b, a, b) written before did, in one instruction (x86 maxsd) instead of two
    masked selects and an add."""
    out, count = _MIN_MAX.subn(lambda m: m.group(1) + m.group(2) + "}\n", c_code)
    if ("casadi_fmax(" in c_code or "casadi_fmin(" in c_code) and not count:
        raise RuntimeError("CasADi's C changed shape: no fmax/fmin helper to rewrite")
    return out


_HELPER = re.compile(r"^casadi_real (casadi_\w+)\([^)]*\) \{(?:[^\n]*\}\n|.*?\n\}\n)", re.M | re.S)


def static_helpers(c_code: str) -> str:
    """CasADi's C with its scalar helpers (casadi_sq, casadi_fabs, casadi_fmax, ...) static, and
    those the file does not call left out.  CasADi defines them with external linkage, one copy
    per file under the function's prefix, and nothing outside the file calls them.  In a
    position-independent build (the runtime's shared library, gcc -O2 -fPIC) an external
    function may be interposed, so gcc calls it through the PLT instead of inlining it: from 425
    places in the ED-7220C's tick, which then took 1.7-1.9x the time of the same tick with them
    inlined (a static build inlines them either way: the firmware and the callgrind counts do
    not change).  The outputs are bit for bit the same.  An unused static function would be a
    warning (-Wunused-function), so the UR5's files that define casadi_sq without calling it
    lose the definition."""
    def one(match: re.Match) -> str:
        rest = c_code[:match.start()] + c_code[match.end():]
        return "static " + match.group(0) if re.search(r"\b" + match.group(1) + r"\(", rest) else ""
    out, count = _HELPER.subn(one, c_code)
    if "\ncasadi_real casadi_" in c_code and not count:
        raise RuntimeError("CasADi's C changed shape: no scalar helper to make static")
    return out


def finished_c(c_code: str) -> str:
    """CasADi's C of one function through the toolchain's passes, in their order: static and
    select helpers, hoisted io, the live-set schedule, then the maths macros (c_math.portable)."""
    return c_math.portable(c_schedule.schedule(hoist_io(select_min_max(static_helpers(c_code)))))


def hoist_io(c_code: str) -> str:
    """CasADi's C with each function's input reads `arg[i]? arg[i][k] : 0` (a null test per
    entry read: ~400 instructions of the Panda's tick) as `in_i[k]`, in_i = arg[i] or, when
    arg[i] is null, a static array of zeros, and its output writes `if (res[j]!=0) res[j][k]=`
    as `if (out_j) out_j[k]=`, out_j = res[j] read once: the same values (a null input still
    reads as zeros, a null output is still skipped)."""
    def body(match: re.Match) -> str:
        text = match.group(2)
        reads = [(int(i), int(k)) for i, k in _READ.findall(text)]
        written = sorted({int(j) for j in _WRITE.findall(text)})
        head = ""
        if reads:
            head += f"  static const casadi_real ftc_zeros[{max(k for _, k in reads) + 1}] = {{0}};\n"
            head += "".join(f"  const casadi_real* in_{i} = arg[{i}] ? arg[{i}] : ftc_zeros;\n"
                            for i in sorted({i for i, _ in reads}))
        head += "".join(f"  casadi_real* out_{j} = res[{j}];\n" for j in written)
        text = _WRITE.sub(r"if (out_\1) out_\1[", _READ.sub(r"in_\1[\2]", text))
        return match.group(1) + head + text + match.group(3)

    return _BODY.sub(body, c_code)


def source_name(function: ca.Function) -> str:
    """The translation unit of a model function: <r>_<fn>.c."""
    return f"{function.name()}.c"


def write_c(out_dir: Path, prefix: str, programs: list[Program], meta: dict, progress: Progress = None) -> dict:
    """Translate, generate and write every file of generated/<prefix>/; returns the manifest.
    Generated C or header files of an earlier run that this one does not write are removed
    (a stale translation unit would be compiled and linked with the new ones).  Every function
    reads its inputs and writes its outputs through hoist_io (the ED-7220C's tick 7,126 -> 6,796
    instructions, the Panda's 12,375 -> 11,951)."""
    functions, callees = [], {}
    for p in programs:
        with stage(progress, f"export {prefix}_{p.name} to CasADi"):
            functions.append(to_casadi(p, prefix, callees))
    shared = [(prog, f) for prog, f in callees.values()]
    shared_names = {f.name() for _, f in shared}
    banner = _banner(meta)
    files, headers = {}, []
    with stage(progress, "C generated"):
        for f in functions + [f for _, f in shared]:
            c_code, h_code = casadi_c(f)
            if f.name() in shared_names:
                c_code = internal_c(c_code, f.name())
            else:
                headers.append((f.name(), h_code))
            code = link_calls(c_code, shared_names - {f.name()})
            code = finished_c(code)
            files[source_name(f)] = banner + c_math.prelude(prefix, code) + code
    files[f"{prefix}.h"] = banner + _header(prefix, joined_header(headers), meta, functions)
    files[f"{prefix}_sim.c"] = banner + c_sim.source(prefix, functions)
    init = c_init.source(prefix, meta)
    if init is not None:
        files[c_init.source_name(prefix)] = banner + init
    manifest = dict(meta)
    manifest["functions"] = {
        f.name(): {"doc": p.doc, "source": source_name(f), "inputs": _port_entries(p.inputs),
                   "outputs": _port_entries(p.outputs),
                   "work": {k: int(getattr(f, f"sz_{k}")()) for k in ("arg", "res", "iw", "w")},
                   "sx_instructions": int(f.n_instructions())}
        for f, p in zip(functions, programs)}
    if shared:       # called by the functions above, one translation unit each
        manifest["shared_functions"] = {
            f.name(): {"doc": p.doc, "source": source_name(f), "inputs": _port_entries(p.inputs),
                       "outputs": _port_entries(p.outputs), "sx_instructions": int(f.n_instructions())}
            for p, f in shared}
    if init is not None:     # the start values of the states: <r>_init.c (c_init.py)
        manifest["init"] = c_init.manifest(prefix, meta)
    manifest["files"] = {name: _sha256(text) for name, text in sorted(files.items())}
    files["manifest.json"] = json.dumps(manifest, indent=2, sort_keys=True) + "\n"
    out_dir.mkdir(parents=True, exist_ok=True)
    for name, text in files.items():
        path = out_dir / name
        if not path.exists() or path.read_text() != text:   # untouched files keep their mtime
            path.write_text(text)
    for path in sorted(out_dir.glob("*.[ch]")):
        if path.name not in files and GENERATED_MARK in path.read_text(errors="replace")[:400]:
            path.unlink()
    if progress:
        progress(f"  C written: {out_dir}/ {', '.join(sorted(files))}")
    return manifest


def _sha256(text: str) -> str:
    return hashlib.sha256(text.encode()).hexdigest()
