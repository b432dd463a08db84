"""Validation of scenario files against a schema, with errors a user can act on.

A schema maps each section to its keys; each key has a :class:`Field`
(type, per-joint pair or not, range).  :func:`validate` rejects an unknown
section or key, a wrong type, a non-finite or out-of-range value with a
:class:`ScenarioError` whose one-line message names the file and the key.
"""

from __future__ import annotations

import math
import reprlib
import tomllib
from pathlib import Path
from typing import Any

import tomli_w

from spacearm.fields import Field
from spacearm.validation import SpacearmError

MAX_FILE_BYTES = 16 * 1024 ** 2  # a scenario file larger than this is refused


class ScenarioError(SpacearmError):
    """A scenario file that cannot be used; the message names file and key."""


class _Short(reprlib.Repr):
    """Bounded ``repr`` for error messages: a value from a file may be a huge
    string, a deeply nested table or an integer of thousands of digits."""

    def __init__(self):
        super().__init__()
        self.maxlevel, self.maxstring, self.maxother = 2, 60, 60
        self.maxlist = self.maxdict = self.maxtuple = 4

    def repr_int(self, x, level):  # noqa: ARG002
        if x.bit_length() > 200:
            return f"an integer of {int(x.bit_length() * math.log10(2)) + 1} digits"
        return repr(x)


show = _Short().repr


def _num(value: Any, f: Field, where: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ScenarioError(f"{where}: expected a number, got {show(value)}")
    try:
        v = float(value)
    except OverflowError:
        v = math.inf if value > 0 else -math.inf
    if math.isnan(v) or (math.isinf(v) and not (f.allow_inf and isinstance(value, float))):
        raise ScenarioError(f"{where}: expected a finite number, got {show(value)}")
    if v < f.lo or v > f.hi or (f.lo_open and v <= f.lo):
        lo = f"> {f.lo:g}" if f.lo_open else f">= {f.lo:g}"
        rng = f"{lo} and <= {f.hi:g}" if math.isfinite(f.hi) else lo
        raise ScenarioError(f"{where}: expected a number {rng}, got {show(value)}")
    return v


def _joints(value: Any, f: Field, where: str, n: int) -> tuple[float, ...]:
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        value = [value] * n
    if not isinstance(value, list) or len(value) != n:
        raise ScenarioError(f"{where}: expected {n} numbers (one per joint) or one number, "
                            f"got {show(value)}")
    return tuple(_num(v, f, f"{where}[{i}]") for i, v in enumerate(value))


def _value(value: Any, f: Field, where: str, n: int = 2) -> Any:
    if f.kind == "float":
        return _num(value, f, where)
    if f.kind == "int":
        if isinstance(value, bool) or not isinstance(value, int):
            raise ScenarioError(f"{where}: expected a whole number, got {show(value)}")
        _num(value, f, where)
        return int(value)
    if f.kind == "bool":
        if not isinstance(value, bool):
            raise ScenarioError(f"{where}: expected true or false, got {show(value)}")
        return value
    if f.kind == "str":
        if not isinstance(value, str):
            raise ScenarioError(f"{where}: expected a string, got {show(value)}")
        if f.choices and value not in f.choices:
            # a name in other case ("CTC", as the summaries print it) is the name
            same = [c for c in f.choices if c.lower() == value.lower()]
            if len(same) == 1:
                return same[0]
            raise ScenarioError(
                f"{where}: expected one of {', '.join(f.choices)}, got {show(value)}")
        return value
    if f.kind == "pair":
        if isinstance(value, (int, float)) and not isinstance(value, bool):
            value = [value, value]
        if not isinstance(value, list) or len(value) != 2:
            raise ScenarioError(
                f"{where}: expected two numbers (one per joint), got {show(value)}")
        return tuple(_num(v, f, f"{where}[{i}]") for i, v in enumerate(value))
    if f.kind == "joints":
        return _joints(value, f, where, n)
    if f.kind == "floats":
        size = f.size if f.per_joint is None else f.per_joint * n
        if f.per_joint is not None and isinstance(value, (int, float)) \
                and not isinstance(value, bool):
            value = [value] * size
        if not isinstance(value, list) or (size is not None and len(value) != size):
            what = f"{size} numbers" if size is not None else "a list of numbers"
            if f.per_joint is not None:
                what += f" ({f.per_joint} per joint, joint-major)"
            raise ScenarioError(f"{where}: expected {what}, got {show(value)}")
        return tuple(_num(v, f, f"{where}[{i}]") for i, v in enumerate(value))
    if f.kind == "points":
        if not isinstance(value, list) or not value:
            raise ScenarioError(f"{where}: expected a list of points of {n} numbers (one per "
                                f"joint), got {show(value)}")
        return tuple(_joints(v, f, f"{where}[{i}]", n) for i, v in enumerate(value))
    raise AssertionError(f"unknown field kind {f.kind}")


def validate(doc: dict, schema: dict[str, dict[str, Field]], source: str,
             n_joints: int = 2) -> dict:
    """Check ``doc`` (parsed TOML) against ``schema``; fill defaults.  Per-joint
    values have ``n_joints`` entries.

    Sections whose schema key ends in ``.*`` (``controllers.*``) take any
    sub-table name listed in the matching schema entries.
    """
    out: dict[str, dict[str, Any]] = {}
    for section, body in doc.items():
        if section not in schema:
            raise ScenarioError(
                f"{source}: unknown section [{show(section)[1:-1]}]; expected one of "
                f"{', '.join('[' + s + ']' for s in schema)}")
        fields = schema[section]
        if not isinstance(body, dict):
            raise ScenarioError(f"{source}: [{section}] must be a table")
        sub = _validate_section(body, fields, f"{source}: [{section}]", n_joints)
        out[section] = sub
    for section, fields in schema.items():
        if section not in out:
            out[section] = _validate_section({}, fields, f"{source}: [{section}]", n_joints)
    return out


def _validate_section(body: dict, fields: dict, where: str, n: int) -> dict:
    res: dict[str, Any] = {}
    for key, value in body.items():
        if key not in fields:
            raise ScenarioError(
                f"{where} unknown key {show(key)}; expected one of {', '.join(fields)}")
        f = fields[key]
        if isinstance(f, dict):  # nested table (e.g. controllers.ctc)
            if not isinstance(value, dict):
                raise ScenarioError(f"{where} {key}: expected a table")
            res[key] = _validate_section(value, f, f"{where[:-1]}.{key}]", n)
        else:
            res[key] = _value(value, f, f"{where} {key}", n)
    for key, f in fields.items():
        if key not in res:
            if isinstance(f, dict):
                res[key] = _validate_section({}, f, f"{where[:-1]}.{key}]", n)
            elif f.default_for(n) is not None:
                res[key] = f.default_for(n)
    return res


def require_scenario_table(raw: dict, source: str) -> dict:
    """The document's ``[scenario]`` table; a file without one (empty, only
    comments, another kind of TOML) is refused rather than run on defaults."""
    sc = raw.get("scenario")
    if not isinstance(sc, dict):
        raise ScenarioError(f"{source}: expected a [scenario] table")
    return sc


def read_toml(path: Path) -> dict:
    """Parse a TOML file; a syntax error, bytes that are not UTF-8 or a file
    that cannot be read become a one-line ScenarioError."""
    try:
        with open(path, "rb") as fh:
            data = fh.read(MAX_FILE_BYTES + 1)
    except FileNotFoundError:
        raise ScenarioError(f"{path}: no such scenario file") from None
    except IsADirectoryError:
        raise ScenarioError(f"{path}: is a directory, not a scenario file") from None
    except (OSError, ValueError) as exc:  # too long a name, NUL in it, permissions...
        why = getattr(exc, "strerror", None) or exc
        raise ScenarioError(f"{path}: cannot read ({why})") from None
    if len(data) > MAX_FILE_BYTES:
        raise ScenarioError(f"{path}: larger than {MAX_FILE_BYTES // 1024 ** 2} MiB; "
                            "not a scenario file")
    try:
        return tomllib.loads(data.decode("utf-8"))
    except UnicodeDecodeError:
        raise ScenarioError(f"{path}: not a UTF-8 TOML file") from None
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{path}: not valid TOML ({exc})") from None
    except RecursionError:
        raise ScenarioError(f"{path}: not valid TOML (arrays or tables nested too "
                            "deeply)") from None
    except MemoryError:
        raise ScenarioError(f"{path}: too large to parse") from None
    except ValueError as exc:  # e.g. an integer of more than 4300 digits
        raise ScenarioError(f"{path}: not valid TOML ({exc})") from None


def comment(text: str) -> str:
    """``text`` as TOML comment lines: a comment cannot hold control characters."""
    lines = []
    for ln in str(text).splitlines() or [""]:
        ln = "".join(ch if ch == "\t" or ch.isprintable() else " " for ch in ln)
        lines.append(f"# {ln}".rstrip())
    return "\n".join(lines)


def _plain(v: Any) -> Any:
    if isinstance(v, dict):
        return {str(k): _plain(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_plain(x) for x in v]
    if hasattr(v, "item") and not isinstance(v, (str, bytes)):  # numpy scalars
        return v.item()
    return v


def dump_toml(doc: dict, header: str = "") -> str:
    """A scenario document as TOML (``tomli_w``: strings escaped, so that what
    is written loads back to the same values), with ``header`` as comments."""
    body = tomli_w.dumps(_plain(doc))
    return (comment(header) + "\n\n" + body) if header else body


def check_timing(source: str, dt: float, sample_time: float,
                 durations: dict[str, float] | None = None,
                 where: str = "[scenario]") -> int:
    """The consistency of a scenario's times, checked at load for every kind
    and command: ``sample_time`` a whole multiple (>= 1) of ``dt``, and every
    duration in ``durations`` (key -> seconds, e.g. ``{"[scenario] t_final":
    20.0}``) at least one control period.  Returns the RK4 steps per period."""
    n = round(sample_time / dt)
    if n < 1 or abs(n * dt - sample_time) > 1e-9 * sample_time:
        raise ScenarioError(f"{source}: {where} sample_time: expected a whole multiple "
                            f"of dt = {dt:g} (and at least dt), got {sample_time:g}")
    for key, v in (durations or {}).items():
        if v + 1e-12 < sample_time:
            raise ScenarioError(f"{source}: {key}: expected at least one control period "
                                f"({where} sample_time = {sample_time:g} s), got {v:g}")
    return n
