"""The project's input files: TOML tables checked field by field, with one error type.

The robot descriptions (codegen/robot_description.py) and the scenarios (ftc_core/scenario/)
read their files through this module, so every bad input ends in one InputError that names
where (the file and the table), the field and what is wrong, on one line:

    scenarios/bad.toml: faults[0]: field 'joint': unknown joint 'elbw' (joints: waist, ...)

Value classes (a fault, a trajectory) check their own fields and raise FieldError(field,
message); Table.build turns that into an InputError at the table it came from.

Only the standard library: codegen and ftc_core both import this module, and it neither.
"""
from __future__ import annotations

import math
import os
import sys
import tomllib
from importlib import import_module
from typing import Any, Callable, Sequence

REQUIRED = object()
_KIND = {bool: "boolean", int: "integer", float: "float", str: "string", list: "array", dict: "table"}


class InputError(ValueError):
    """A bad input: `where` (file and table), `field` (None: the table or file as a whole) and
    `message`; str() is the one line a user sees."""

    def __init__(self, where: str, field: str | None, message: str):
        self.where, self.field, self.message = where, field, message
        text = f"field {field!r}: {message}" if field else message
        super().__init__(f"{where}: {text}" if where else text)


class FieldError(ValueError):
    """A value object rejects one of its fields; the caller knows the file (Table.build)."""

    def __init__(self, field: str, message: str, owner: str = ""):
        self.field, self.message = field, message
        super().__init__(f"{owner} {field!r}: {message}".lstrip())


def describe(value: Any) -> str:
    """A raw TOML value for an error message: its kind and (shortened) text."""
    text = repr(value)
    if len(text) > 60:
        text = text[:57] + "..."
    return f"{_KIND.get(type(value), type(value).__name__)} {text}"


def read_toml(path: str | os.PathLike, where: str, error: type[InputError] = InputError) -> tuple[dict, bytes]:
    """(the parsed document, the file's bytes); unreadable, non-UTF-8 or invalid TOML raise
    `error` naming `where`."""
    try:
        with open(path, "rb") as f:
            data = f.read()
    except OSError as exc:
        raise error(where, None, f"cannot read: {exc.strerror or exc}") from None
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise error(where, None, f"not valid TOML: not UTF-8 text (byte 0x{data[exc.start]:02x} at "
                                 f"offset {exc.start})") from None
    if "\0" in text:
        raise error(where, None, f"not valid TOML: a NUL byte at offset {text.index(chr(0))} (a binary file?)")
    try:
        return tomllib.loads(text), data
    except tomllib.TOMLDecodeError as exc:
        raise error(where, None, f"not valid TOML: {exc}") from None


class Table:
    """One TOML table; every error names `where` and the field, as `error`."""

    def __init__(self, data: Any, where: str, allowed: Sequence[str], error: type[InputError] = InputError):
        self.where, self.error = where, error
        if not isinstance(data, dict):
            raise error(where, None, f"must be a table, got {describe(data)}")
        unknown = [key for key in data if key not in allowed]
        if unknown:
            raise error(where, None, f"unknown key {unknown[0]!r} (allowed: {', '.join(allowed)})")
        self.data = data

    def fail(self, key: str | None, message: str):
        raise self.error(self.where, key, message)

    def has(self, key: str) -> bool:
        return key in self.data

    def raw(self, key: str, default=REQUIRED):
        if key in self.data:
            return self.data[key]
        if default is REQUIRED:
            self.fail(key, "missing")
        return default

    def number(self, key: str, default=REQUIRED, *, low=None, above=None, high=None) -> float:
        """A finite number, low <= x, above < x, x <= high (each bound optional)."""
        if key not in self.data and default is not REQUIRED:
            return default
        return self._check_number(key, self.raw(key), low, above, high)

    def _check_number(self, key, value, low=None, above=None, high=None, element: str = "") -> float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            self.fail(key, f"{element}must be a number, got {describe(value)}")
        try:
            x = float(value)
        except OverflowError:
            x = math.inf
        if not math.isfinite(x):
            self.fail(key, f"{element}must be finite, got {value!r}")
        if low is not None and x < low:
            self.fail(key, f"{element}must be >= {low:g}, got {x!r}")
        if above is not None and x <= above:
            self.fail(key, f"{element}must be > {above:g}, got {x!r}")
        if high is not None and x > high:
            self.fail(key, f"{element}must be <= {high:g}, got {x!r}")
        return x

    def numbers(self, key: str, default=REQUIRED, *, size: int | None = None, scalar_ok: bool = False,
                low=None, above=None, high=None) -> tuple[float, ...]:
        """An array of finite numbers (of `size` entries); scalar_ok: one number for all."""
        if key not in self.data and default is not REQUIRED:
            return default
        value = self.raw(key)
        if scalar_ok and not isinstance(value, list):
            return (self._check_number(key, value, low, above, high),) * size
        if not isinstance(value, list) or (size is not None and len(value) != size):
            count = f"{size} " if size is not None else ""
            self.fail(key, f"must be an array of {count}numbers, got {describe(value)}")
        return tuple(self._check_number(key, v, low, above, high, f"element {k}: ") for k, v in enumerate(value))

    def integer(self, key: str, default=REQUIRED, *, low=None, high=None) -> int:
        if key not in self.data and default is not REQUIRED:
            return default
        value = self.raw(key)
        if isinstance(value, bool) or not isinstance(value, int):
            self.fail(key, f"must be an integer, got {describe(value)}")
        if (low is not None and value < low) or (high is not None and value > high):
            self.fail(key, f"must be an integer in [{low}, {high}], got {value}")
        return value

    def boolean(self, key: str, default=REQUIRED) -> bool:
        value = self.raw(key, default)
        if not isinstance(value, bool):
            self.fail(key, f"must be true or false, got {describe(value)}")
        return value

    def text(self, key: str, default=REQUIRED, choices: Sequence[str] | None = None) -> str:
        if key not in self.data and default is not REQUIRED:
            return default
        value = self.raw(key)
        if not isinstance(value, str):
            self.fail(key, f"must be a string, got {describe(value)}")
        if choices is not None and value not in choices:
            self.fail(key, f"must be one of {', '.join(map(repr, choices))}, got {value!r}")
        return value

    def table(self, key: str, allowed: Sequence[str], default=REQUIRED, where: str | None = None) -> "Table":
        """The sub-table `key` (`default` when absent), named `where` (default 'WHERE: key')."""
        if key not in self.data and default is not REQUIRED:
            return Table(default, where or f"{self.where}: {key}", allowed, self.error)
        value = self.raw(key)
        if not isinstance(value, dict):
            self.fail(key, f"must be a table, got {describe(value)}")
        return Table(value, where or f"{self.where}: {key}", allowed, self.error)

    def tables(self, key: str, default=REQUIRED, *, what: str | None = None) -> list:
        """An array of tables ([[key]]), possibly empty."""
        value = self.raw(key, default)
        if not isinstance(value, list) or not all(isinstance(v, dict) for v in value):
            self.fail(key, f"must be an array of tables ([[{what or key}]]), got {describe(value)}")
        return value

    def choice(self, key: str, names: Sequence[str], what: str) -> int:
        """The index of a name (a joint's) among `names`."""
        name = self.text(key)
        if name not in names:
            self.fail(key, f"unknown {what} {name!r} ({what}s: {', '.join(names)})")
        return list(names).index(name)

    def build(self, cls, **kwargs):
        """cls(**kwargs), its FieldError reported as an error of this table's field."""
        try:
            return cls(**kwargs)
        except FieldError as exc:
            self.fail(exc.field, exc.message)


def output_folder(text, option: str = "--out", error: type[InputError] = InputError):
    """An output folder option, created and probed for writing before any work: `error` in one
    line naming the option otherwise (an empty one too: Path('') would be the current folder)."""
    from pathlib import Path

    if not str(text).strip():
        raise error(option, None, f"must name a folder, got {str(text)!r}")
    out = Path(text)
    try:
        out.mkdir(parents=True, exist_ok=True)
        probe = out / ".ftc-write-test"
        probe.write_text("")
        probe.unlink()
    except OSError as exc:
        raise error(f"{option} {out}", None, f"cannot write there: {exc.strerror or exc}") from None
    return out


class MissingExtra(InputError):
    """A command whose optional dependencies are not installed (a plain `pip install .`)."""


def require_extra(command: str, extra: str, modules: Sequence[str]) -> None:
    """Raise MissingExtra, one line naming the extra to install, if any of `modules` cannot be
    imported: `ftc campaign needs the campaign extra (missing: pyarrow): pip install
    'ftc-toolchain[campaign]'`."""
    missing = []
    for name in modules:
        try:
            import_module(name)
        except ImportError:
            missing.append(name)
    if missing:
        raise MissingExtra(command, None, f"needs the {extra} extra (missing: {', '.join(missing)}): "
                                          f"pip install 'ftc-toolchain[{extra}]'")


def guarded(prog: str, body: Callable[[], int], prefix: str = "", environment: tuple = ()) -> int:
    """Run a command's body so that no traceback reaches a user: an InputError prints its one
    line (after `prefix`) and gives exit code 2, as do the `environment` errors (a missing
    compiler, an unwritable folder); a bug gives one line and 3 ($FTC_DEBUG=1 re-raises it)."""
    def first_line(exc) -> str:
        return str(exc).splitlines()[0] if str(exc) else type(exc).__name__

    try:
        return body()
    except InputError as exc:
        print(prefix + first_line(exc), file=sys.stderr)
        return 2
    except BrokenPipeError:             # `ftc list | head`: the reader left; end as a SIGPIPE would, quietly
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 141
    except environment as exc:
        print(f"{prog}: {first_line(exc)}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"{prog}: interrupted", file=sys.stderr)
        return 130
    except Exception as exc:
        if os.environ.get("FTC_DEBUG"):
            raise
        print(f"{prog}: internal error: {type(exc).__name__}: {first_line(exc)} (FTC_DEBUG=1 shows the "
              "traceback)", file=sys.stderr)
        return 3
