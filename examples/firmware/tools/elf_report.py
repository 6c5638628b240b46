"""The servo firmware's ELF, read with binutils and gcc's -fstack-usage files (stdlib only):
function sizes and disassembly, the static call graph and its deepest stack, a Cortex-M4 cycle
model, and the counts the qemu run logs.  fwtool.py's report builds its figures from these."""
from __future__ import annotations

import re
import shutil
import subprocess
from pathlib import Path


def tool(prefix: str, name: str) -> str:
    exe = shutil.which(prefix + name)
    if not exe:
        raise SystemExit(f"fwtool: {prefix + name} not found")
    return exe


def symbols(nm: str, elf: Path) -> dict:
    """name -> (address, size) of the functions in elf."""
    out = subprocess.run([nm, "-S", "--defined-only", str(elf)], capture_output=True, text=True,
                         check=True).stdout
    syms = {}
    for line in out.splitlines():
        parts = line.split()
        if len(parts) == 4 and parts[2] in "tT":
            syms[parts[3]] = (int(parts[0], 16) & ~1, int(parts[1], 16))
    return syms


def disassembly(objdump: str, elf: Path) -> dict:
    """function name -> list of (mnemonic, operands) from objdump -d."""
    out = subprocess.run([objdump, "-d", "--no-show-raw-insn", str(elf)], capture_output=True,
                         text=True, check=True).stdout
    funcs, current = {}, None
    for line in out.splitlines():
        head = re.match(r"^[0-9a-f]+ <([^>]+)>:$", line)
        if head:
            current = funcs.setdefault(head.group(1), [])
            continue
        ins = re.match(r"^\s+[0-9a-f]+:\s+(\S+)\s*(.*)$", line)
        if ins and current is not None and not ins.group(1).startswith("."):
            current.append((ins.group(1), ins.group(2)))
    return funcs


def callees(insns) -> set:
    return {m.group(1) for mn, ops in insns if mn.startswith(("bl", "b.w", "b"))
            for m in [re.search(r"<([^>+]+)>", ops)] if m and mn in ("bl", "blx", "b", "b.w")}


def body_of(funcs: dict, name: str) -> str:
    """The function that does name's work: name itself, or, when gcc compiled it to one tail
    call (b <f>; it does once CasADi's static worker is too large to inline into its public
    wrapper), the function it branches to, followed along such chains."""
    seen = {name}
    while len(funcs.get(name, [])) == 1 and funcs[name][0][0] in ("b", "b.w"):
        target = re.search(r"<([^>+]+)>", funcs[name][0][1])
        if not target or target.group(1) in seen or target.group(1) not in funcs:
            break
        name = target.group(1)
        seen.add(name)
    return name


def call_graph(funcs: dict, root: str) -> list:
    seen, todo = [], [root]
    while todo:
        f = todo.pop()
        if f in seen or f not in funcs:
            continue
        seen.append(f)
        todo.extend(sorted(callees(funcs[f]) - {f}))
    return seen


def stack_usage(su_dir: Path) -> dict:
    """function -> (bytes, kind) from the -fstack-usage files."""
    out = {}
    dirs = su_dir if isinstance(su_dir, (list, tuple)) else [su_dir]
    for su in sorted({f for d in dirs for f in Path(d).rglob("*.su")}):
        for line in su.read_text().splitlines():
            loc, size, kind = line.rsplit("\t", 2)
            out[loc.rsplit(":", 1)[-1]] = (int(size), kind)
    return out


def frame(stack: dict, name: str, default=(None, "?")) -> tuple:
    """name's (bytes, kind) from the -fstack-usage files: gcc's .su names a clone "f.constprop"
    where the ELF has "f.constprop.0"."""
    return stack.get(name, stack.get(re.sub(r"\.\d+$", "", name), default))


def worst_stack(funcs: dict, stack: dict, root: str, memo=None) -> tuple[int, list]:
    """Deepest static frame sum along the call graph from root (functions without .su: 0)."""
    memo = {} if memo is None else memo
    if root in memo:
        return memo[root]
    memo[root] = (0, [root])   # recursion guard
    own = frame(stack, root, (0, ""))[0]
    best = (0, [])
    for callee in sorted(callees(funcs.get(root, [])) - {root}):
        depth = worst_stack(funcs, stack, callee, memo)
        if depth[0] > best[0]:
            best = depth
    memo[root] = (own + best[0], [root] + best[1])
    return memo[root]


def cycles(mnemonic: str, operands: str) -> float:
    """Cortex-M4F cycles of one instruction, zero wait states (Cortex-M4 TRM, FPv4-SP timing
    tables): loads/stores 2 (1 + N for lists), VDIV/VSQRT 14, VMLA-class 3, calls 4, other
    branches 2 (taken 2-4, not taken 1), integer divide 7, everything else 1."""
    m = mnemonic.split(".")[0]
    m = re.sub(r"(eq|ne|cs|cc|mi|pl|vs|vc|hi|ls|ge|lt|gt|le|al)$", "", m) if len(m) > 3 else m
    regs = operands.count(",") + 1 if "{" in operands else 1
    if m in ("vdiv", "vsqrt"):
        return 14.0
    if m in ("vmla", "vmls", "vnmla", "vnmls", "vfma", "vfms", "vfnma", "vfnms"):
        return 3.0
    if m in ("vldm", "vstm", "vpush", "vpop", "ldm", "stm", "push", "pop", "ldmia", "stmia", "stmdb"):
        return 1.0 + regs
    if m.startswith(("vldr", "vstr", "ldr", "str")):
        return 2.0
    if m in ("bl", "blx"):
        return 4.0
    if m in ("b", "bx", "cbz", "cbnz") or re.fullmatch(r"b(eq|ne|cs|cc|mi|pl|vs|vc|hi|ls|ge|lt|gt|le)", mnemonic.split(".")[0]):
        return 2.0
    if m in ("sdiv", "udiv"):
        return 7.0
    return 1.0


def measured(log: Path) -> dict:
    """key=value lines of the target's semihosting output."""
    out = {}
    for line in Path(log).read_text().splitlines():
        m = re.match(r"^(\w+)=(-?\d+)$", line.strip())
        if m:
            out[m.group(1)] = int(m.group(2))
    return out


