"""A straight-line program: the form every derived function takes before export.

Derivation modules return SymPy objects; a Program orders them as assignments
(symbol = expression over the inputs and earlier symbols) followed by outputs.
Naming intermediate results keeps trees small (M_ij, a factorisation, a friction
state are computed once), and lets one program be inlined into another with fresh
names (a plant step evaluates the forward dynamics at several stages).
A symbol may be assigned again (the s_i = sin q_i, c_i = cos q_i of a second pose): as in
C, an expression means what its symbols hold where it is used.
A program may also call another one (Program.call): the callee's outputs are assigned to
fresh symbols by one Call entry, and the exporter writes the callee once, as a C function of
its own that every caller calls, instead of a copy in each (the recursions of a 6-7 joint arm
are most of its C).
The exporter (export.py) is the only place that turns a Program into CasADi and C.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import sympy as sp


@dataclass(frozen=True)
class Port:
    """A named vector input or output with its unit, as the manifest describes it."""

    name: str
    value: sp.Matrix          # inputs: a column of Symbols; outputs: a Matrix of expressions
    unit: str
    doc: str
    nonfinite_ok: bool = False  # an input the function must accept NaN/Inf in (sensor readings)

    @property
    def shape(self) -> tuple[int, int]:
        return tuple(self.value.shape)


@dataclass(frozen=True, eq=False)
class Call:
    """The right-hand side of a call entry in Program.assignments, whose left-hand side is the
    tuple of fresh symbols that receive the callee's outputs (each output row-major, in order)."""

    callee: "Program"
    args: tuple               # one Matrix per callee input


@dataclass
class Program:
    name: str
    doc: str
    inputs: list[Port] = field(default_factory=list)
    # (symbol, expression), or (tuple of symbols, Call) for a call of another program
    assignments: list[tuple[sp.Symbol, sp.Expr] | tuple[tuple, Call]] = field(default_factory=list)
    outputs: list[Port] = field(default_factory=list)
    _counter: int = 0

    def input(self, name: str, size: int, unit: str, doc: str, nonfinite_ok: bool = False) -> sp.Matrix:
        """Declare an input column; returns its symbols."""
        syms = sp.Matrix(sp.symbols(f"{name}_0:{size}", real=True)) if size > 1 else \
            sp.Matrix([sp.Symbol(f"{name}_0", real=True)])
        self.inputs.append(Port(name, syms, unit, doc, nonfinite_ok))
        return syms

    def let(self, expr, hint: str = "t") -> sp.Expr:
        """Name `expr` unless it is already a number or a symbol."""
        expr = sp.sympify(expr)
        if expr.is_Number or expr.is_Symbol:
            return expr
        sym = self._fresh(hint)
        self.assignments.append((sym, expr))
        return sym

    def _fresh(self, hint: str) -> sp.Symbol:
        self._counter += 1
        return sp.Symbol(f"{hint}_{self._counter}", real=True)

    def let_matrix(self, mat: sp.Matrix, hint: str) -> sp.Matrix:
        return mat.applyfunc(lambda e: self.let(e, hint))

    def output(self, name: str, value: sp.Matrix, unit: str, doc: str) -> None:
        self.outputs.append(Port(name, sp.Matrix(value), unit, doc))

    def inline(self, other: "Program", args: list[sp.Matrix], hint: str) -> list[sp.Matrix]:
        """Evaluate `other` at `args` (one matrix per input) inside this program.

        Its assignments are copied with fresh names (its calls stay calls); returns its outputs."""
        subs = {}
        for port, arg in zip(other.inputs, args, strict=True):
            subs.update(zip(port.value, sp.Matrix(arg)))
        for target, expr in other.assignments:
            if isinstance(expr, Call):
                outs = self.call(expr.callee, [a.xreplace(subs) for a in expr.args], hint)
                subs.update(zip(target, [e for m in outs for e in m]))
            else:
                subs[target] = self.let(expr.xreplace(subs), hint)
        return [port.value.xreplace(subs) for port in other.outputs]

    def call(self, other: "Program", args: list[sp.Matrix], hint: str) -> list[sp.Matrix]:
        """Evaluate `other` at `args` (one matrix per input) by a call: its outputs, as fresh
        symbols of this program.  The C has one copy of `other`, however many programs call it."""
        args = tuple(sp.Matrix(a) for a in args)
        for port, arg in zip(other.inputs, args, strict=True):
            if len(arg) != len(port.value):
                raise ValueError(f"{other.name}: input {port.name} has {len(port.value)} entries, got {len(arg)}")
        outs = [sp.Matrix(*port.shape, lambda i, j: self._fresh(hint)) for port in other.outputs]
        self.assignments.append((tuple(e for m in outs for e in m), Call(other, args)))
        return outs
