"""The public API has numpydoc docstrings, in the spirit of python-control's docstrings_test:
every parameter of a public function is named under "Parameters", and a function that returns
something says what under "Returns".  The public API is what docs/runtime.md and the README
show: ftc_core.load and the Robot, the simulations, the gain design, the scenario and campaign
entry points."""
import ast
import importlib
import inspect
import re
import textwrap

import pytest

PUBLIC = [
    "ftc_core.load", "ftc_core.Robot",
    "ftc_core.simulate.simulate", "ftc_core.simulate.simulate_ftc",
    "ftc_core.design.gains_for_bandwidth", "ftc_core.design.tick_params",
    "ftc_core.scenario.load", "ftc_core.scenario.run",
    "ftc_core.campaign.spec.load", "ftc_core.campaign.runner.execute", "ftc_core.campaign.summary.summarize",
]
SECTION = re.compile(r"^(\w[\w ]*)\n-{3,}\n", re.M)
ENTRY = re.compile(r"^(\*{0,2}\w+(?:\s*,\s*\*{0,2}\w+)*)\s*(?::|$)")


def resolve(dotted: str):
    module, name = dotted.rsplit(".", 1)
    return getattr(importlib.import_module(module), name)


def sections(doc: str) -> dict[str, str]:
    """numpydoc sections of a docstring: {heading: body}."""
    parts = SECTION.split(doc)
    return {parts[i].strip(): parts[i + 1] for i in range(1, len(parts) - 1, 2)}


def documented(body: str) -> set[str]:
    """The names a Parameters section documents: its unindented `name : type` lines."""
    names = set()
    for line in body.splitlines():
        match = ENTRY.match(line) if line and not line[0].isspace() else None
        if match:
            names.update(n.strip().lstrip("*") for n in match.group(1).split(","))
    return names


def returns_value(fn) -> bool:
    """The function has a `return <value>` (not None) or a yield, in its own body."""
    tree = ast.parse(textwrap.dedent(inspect.getsource(fn)))
    body = tree.body[0]
    stack, found = list(body.body), False
    while stack:
        node = stack.pop()
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.Lambda, ast.ClassDef)):
            continue                                   # nested definitions return for themselves
        if isinstance(node, (ast.Yield, ast.YieldFrom)) or (
                isinstance(node, ast.Return) and node.value is not None
                and not (isinstance(node.value, ast.Constant) and node.value.value is None)):
            found = True
        stack.extend(ast.iter_child_nodes(node))
    return found


def problems(fn, where: str, skip_first: bool = False, doc: str | None = None) -> list[str]:
    """What the docstring of `fn` (or `doc`) lacks, one line each."""
    doc = doc or inspect.getdoc(fn)
    if not doc:
        return [f"{where}: no docstring"]
    found = sections(doc)
    params = [p for p in inspect.signature(fn).parameters.values()][1 if skip_first else 0:]
    missing = [p.name for p in params if p.name not in documented(found.get("Parameters", ""))]
    out = [f"{where}: parameter '{name}' not under Parameters" for name in missing]
    if returns_value(fn) and "Returns" not in found and "Yields" not in found:
        out.append(f"{where}: returns a value, no Returns section")
    return out


def api_problems(dotted: str) -> list[str]:
    obj = resolve(dotted)
    if not inspect.isclass(obj):
        return problems(obj, dotted)
    out = [] if inspect.getdoc(obj) else [f"{dotted}: no class docstring"]
    for name, member in vars(obj).items():
        if name.startswith("_") and name != "__init__":
            continue
        if isinstance(member, property):
            out += [] if inspect.getdoc(member) else [f"{dotted}.{name}: no docstring"]
        elif name == "__init__":            # numpydoc: the constructor's parameters in the class docstring
            out += problems(member, dotted, skip_first=True, doc=inspect.getdoc(obj))
        elif inspect.isfunction(member):
            out += problems(member, f"{dotted}.{name}", skip_first=True)
    return out


@pytest.mark.parametrize("dotted", PUBLIC)
def test_public_api_is_documented(dotted):
    assert api_problems(dotted) == []


def test_the_check_finds_an_undocumented_parameter_and_return():
    def documented_fn(a, b=1):
        """One line.

        Parameters
        ----------
        a, b : float
            Two numbers.

        Returns
        -------
        float
        """
        return a + b

    def missing_b(a, b):
        """One line.

        Parameters
        ----------
        a : float
        """
        return a * b

    def no_return_needed(a):
        """One line.

        Parameters
        ----------
        a : list
        """
        a.append(1)

    assert problems(documented_fn, "f") == []
    assert problems(missing_b, "g") == ["g: parameter 'b' not under Parameters",
                                        "g: returns a value, no Returns section"]
    assert problems(no_return_needed, "h") == []
    assert problems(lambda x: x, "l") == ["l: no docstring"]
