"""The order of CasADi's straight-line C statements, chosen to keep few values live at once.

CasADi writes a function's body in the order it sorted its expression graph: each output's
operations where that output first needs them.  Values that outputs far apart share then stay
live across most of the body.  In the ED-7220C's tick 258 values are live at once at the peak
and 155 on average (in a register-file of 16 on x86-64 and 32 single-precision on the
Cortex-M4F), so gcc spills and reloads them: 1,599 of the tick's 6,408 x86 instructions move
values to and from the stack.

schedule(c_code) reorders each straight-line body by list scheduling.  Of the statements whose
operands are computed, it takes the one that adds the fewest values to the live set (its result,
less the operands it reads for the last time), the earliest in CasADi's order among equals.
Statements with no operand, input reads and constants, go just before their first reader.
Then it names the values again, each name free again after its value's last read (as CasADi
names them), so the C declares about as many variables as the live set's peak: the tick's 418
CasADi names are 277, and its stack moves 1,599 -> 1,379 (the x86 tick 6,503 -> 6,394
instructions a call, callgrind; docs/performance.md).

Only the order changes: every statement is the same operation on the same operands, so every
output is bit for bit CasADi's.  Outputs must not alias inputs, as with CasADi's own order (its
bodies read inputs after writing outputs too).  A body with any other statement (a call into a
shared function, and its argument set-up) is left as CasADi wrote it.
"""
from __future__ import annotations

import heapq
import re

_BODY = re.compile(r"(static int casadi_f\d+\(const casadi_real\*\* arg, casadi_real\*\* res, "
                   r"casadi_int\* iw, casadi_real\* w, int mem\) \{\n)(.*?)(  return 0;\n\}\n)", re.S)
_DECLARATION = re.compile(r"^  casadi_real a\d+(?:, a\d+)*;$")
_ASSIGN = re.compile(r"^  a(\d+)=(.*);$")
_STORE = re.compile(r"^  (if \(out_\d+\) out_\d+\[\d+\]=)a(\d+);$")
_NAME = re.compile(r"\ba(\d+)\b")
NAMES_PER_LINE = 12   # CasADi's declaration lines


def schedule(c_code: str) -> str:
    """c_code with each straight-line function body reordered and its values renamed (above)."""
    return _BODY.sub(lambda m: m.group(1) + _schedule_body(m.group(2)) + m.group(3), c_code)


def _schedule_body(body: str) -> str:
    lines = body.rstrip("\n").split("\n")
    start = next((k for k, line in enumerate(lines) if _ASSIGN.match(line) or _STORE.match(line)), len(lines))
    head = [line for line in lines[:start] if not _DECLARATION.match(line)]
    if not all(_ASSIGN.match(line) or _STORE.match(line) for line in lines[start:]):
        return body
    statements = _single_assignment(lines[start:])
    order = _list_schedule(statements)
    return "\n".join(head + _named(statements, order)) + "\n"


class _Statement:
    """One statement as an operation on values: its text with {k} for its k-th operand (value
    indices into the body's statements), and whether it defines a value (else an output write)."""
    __slots__ = ("template", "operands", "defines")

    def __init__(self, template: str, operands: list[int], defines: bool):
        self.template, self.operands, self.defines = template, operands, defines


def _single_assignment(lines: list[str]) -> list[_Statement]:
    """The statements with each CasADi name resolved to the statement that last assigned it."""
    latest, statements = {}, []
    for line in lines:
        match = _ASSIGN.match(line)
        defines = match is not None
        if not defines:
            store = _STORE.match(line)
        text = match.group(2) if defines else store.group(1) + "a" + store.group(2)
        operands = []

        def operand(name: re.Match) -> str:
            operands.append(latest[name.group(1)])
            return "{" + str(len(operands) - 1) + "}"

        statements.append(_Statement(_NAME.sub(operand, text.replace("{", "{{").replace("}", "}}")),
                                     operands, defines))
        if defines:
            latest[match.group(1)] = len(statements) - 1
    return statements


def _list_schedule(statements: list[_Statement]) -> list[int]:
    """The statements' order: greedy on the live set's growth (module docstring)."""
    n = len(statements)
    free = [s.defines and not s.operands for s in statements]
    readers = [[] for _ in range(n)]
    for k, s in enumerate(statements):
        for v in dict.fromkeys(s.operands):
            readers[v].append(k)
    unread = [len(r) for r in readers]              # readers not yet scheduled
    waiting = [sum(1 for v in dict.fromkeys(s.operands) if not free[v]) for s in statements]
    done = [False] * n

    def growth(k: int) -> int:
        s = statements[k]
        last_reads = sum(1 for v in dict.fromkeys(s.operands) if not free[v] and unread[v] == 1)
        return (1 if s.defines and readers[k] else 0) - last_reads

    ready = [(growth(k), k) for k in range(n) if not free[k] and waiting[k] == 0]
    heapq.heapify(ready)
    order = []
    while ready:
        score, k = heapq.heappop(ready)
        if done[k] or score != growth(k):      # stale: pushed again with its lower growth
            continue
        done[k] = True
        for v in dict.fromkeys(statements[k].operands):
            if free[v] and not done[v]:
                done[v] = True
                order.append(v)
        order.append(k)
        for v in dict.fromkeys(statements[k].operands):
            unread[v] -= 1
            if unread[v] == 1 and not free[v]:     # its last reader now frees it: lower growth
                last = next(r for r in readers[v] if not done[r])
                if waiting[last] == 0:
                    heapq.heappush(ready, (growth(last), last))
        for r in readers[k]:
            waiting[r] -= 1
            if waiting[r] == 0 and not free[r]:
                heapq.heappush(ready, (growth(r), r))
    if len(order) != n:
        raise RuntimeError(f"c_schedule: {n - len(order)} statements left unscheduled (a cycle?)")
    return order


def _named(statements: list[_Statement], order: list[int]) -> list[str]:
    """The statements in `order` as C, each value named a<i> with names reused after a value's
    last read (a statement may take the name its operand frees), and the declarations first."""
    position = {k: p for p, k in enumerate(order)}
    last_read = {}
    for k in order:
        for v in statements[k].operands:
            last_read[v] = position[k]
    names, free_names, count, out = {}, [], 0, []
    for p, k in enumerate(order):
        s = statements[k]
        text = s.template.format(*(names[v] for v in s.operands))
        for v in dict.fromkeys(s.operands):
            if last_read[v] == p:
                heapq.heappush(free_names, int(names[v][1:]))
        if s.defines:
            if free_names:
                index = heapq.heappop(free_names)
            else:
                index, count = count, count + 1
            names[k] = f"a{index}"
            out.append(f"  {names[k]}={text};")
            if k not in last_read:                 # never read: its name is free at once
                heapq.heappush(free_names, index)
        else:
            out.append(f"  {text};")
    width = len(str(count - 1))
    pad = lambda line: _NAME.sub(lambda m: "a" + m.group(1).zfill(width), line)
    declared = [f"a{str(i).zfill(width)}" for i in range(count)]
    declarations = ["  casadi_real " + ", ".join(declared[i:i + NAMES_PER_LINE]) + ";"
                    for i in range(0, count, NAMES_PER_LINE)]
    return declarations + [pad(line) for line in out]
