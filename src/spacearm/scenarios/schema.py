"""Validation of scenario files against a schema, with errors a user can act on.

A schema maps each section to its keys; each key has a :class:`Field`
(type, per-joint pair or not, range).  :func:`validate` rejects an unknown
section or key, a wrong type, a non-finite or out-of-range value with a
:class:`ScenarioError` whose one-line message names the file and the key.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from spacearm.validation import SpacearmError


class ScenarioError(SpacearmError):
    """A scenario file that cannot be used; the message names file and key."""


@dataclass(frozen=True)
class Field:
    """One key of a scenario section.

    kind: ``"float"``, ``"int"``, ``"bool"``, ``"str"``, ``"pair"`` (two
    floats, one per joint; a single number is broadcast), ``"floats"`` (a list
    of floats of length ``size``), ``"pairs"`` (a list of pairs).
    """

    kind: str
    default: Any = None
    lo: float = -math.inf
    hi: float = math.inf
    lo_open: bool = False
    choices: tuple[str, ...] = ()
    size: int | None = None
    allow_inf: bool = False
    doc: str = ""


def _num(value: Any, f: Field, where: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ScenarioError(f"{where}: expected a number, got {value!r}")
    v = float(value)
    if math.isnan(v) or (math.isinf(v) and not f.allow_inf):
        raise ScenarioError(f"{where}: expected a finite number, got {value!r}")
    if v < f.lo or v > f.hi or (f.lo_open and v <= f.lo):
        lo = f"> {f.lo:g}" if f.lo_open else f">= {f.lo:g}"
        rng = f"{lo} and <= {f.hi:g}" if math.isfinite(f.hi) else lo
        raise ScenarioError(f"{where}: expected a number {rng}, got {value!r}")
    return v


def _value(value: Any, f: Field, where: str) -> Any:
    if f.kind == "float":
        return _num(value, f, where)
    if f.kind == "int":
        if isinstance(value, bool) or not isinstance(value, int):
            raise ScenarioError(f"{where}: expected a whole number, got {value!r}")
        _num(value, f, where)
        return int(value)
    if f.kind == "bool":
        if not isinstance(value, bool):
            raise ScenarioError(f"{where}: expected true or false, got {value!r}")
        return value
    if f.kind == "str":
        if not isinstance(value, str):
            raise ScenarioError(f"{where}: expected a string, got {value!r}")
        if f.choices and value not in f.choices:
            raise ScenarioError(
                f"{where}: expected one of {', '.join(f.choices)}, got {value!r}")
        return value
    if f.kind == "pair":
        if isinstance(value, (int, float)) and not isinstance(value, bool):
            value = [value, value]
        if not isinstance(value, list) or len(value) != 2:
            raise ScenarioError(f"{where}: expected two numbers (one per joint), got {value!r}")
        return tuple(_num(v, f, f"{where}[{i}]") for i, v in enumerate(value))
    if f.kind == "floats":
        if not isinstance(value, list) or (f.size is not None and len(value) != f.size):
            n = f"{f.size} numbers" if f.size is not None else "a list of numbers"
            raise ScenarioError(f"{where}: expected {n}, got {value!r}")
        return tuple(_num(v, f, f"{where}[{i}]") for i, v in enumerate(value))
    if f.kind == "pairs":
        if not isinstance(value, list) or not value:
            raise ScenarioError(f"{where}: expected a list of [q1, q2] pairs, got {value!r}")
        pf = Field("pair", lo=f.lo, hi=f.hi)
        return tuple(_value(v, pf, f"{where}[{i}]") for i, v in enumerate(value))
    raise AssertionError(f"unknown field kind {f.kind}")


def validate(doc: dict, schema: dict[str, dict[str, Field]], source: str) -> dict:
    """Check ``doc`` (parsed TOML) against ``schema``; fill defaults.

    Sections whose schema key ends in ``.*`` (``controllers.*``) take any
    sub-table name listed in the matching schema entries.
    """
    out: dict[str, dict[str, Any]] = {}
    for section, body in doc.items():
        if section not in schema:
            raise ScenarioError(
                f"{source}: unknown section [{section}]; expected one of "
                f"{', '.join('[' + s + ']' for s in schema)}")
        fields = schema[section]
        if not isinstance(body, dict):
            raise ScenarioError(f"{source}: [{section}] must be a table")
        sub = _validate_section(body, fields, f"{source}: [{section}]")
        out[section] = sub
    for section, fields in schema.items():
        if section not in out:
            out[section] = _validate_section({}, fields, f"{source}: [{section}]")
    return out


def _validate_section(body: dict, fields: dict, where: str) -> dict:
    res: dict[str, Any] = {}
    for key, value in body.items():
        if key not in fields:
            raise ScenarioError(
                f"{where} unknown key {key!r}; expected one of {', '.join(fields)}")
        f = fields[key]
        if isinstance(f, dict):  # nested table (e.g. controllers.ctc)
            if not isinstance(value, dict):
                raise ScenarioError(f"{where} {key}: expected a table")
            res[key] = _validate_section(value, f, f"{where[:-1]}.{key}]")
        else:
            res[key] = _value(value, f, f"{where} {key}")
    for key, f in fields.items():
        if key not in res:
            if isinstance(f, dict):
                res[key] = _validate_section({}, f, f"{where[:-1]}.{key}]")
            elif f.default is not None:
                res[key] = f.default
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
            return tomllib.load(fh)
    except FileNotFoundError:
        raise ScenarioError(f"{path}: no such scenario file") from None
    except UnicodeDecodeError:
        raise ScenarioError(f"{path}: not a UTF-8 TOML file") from None
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{path}: not valid TOML ({exc})") from None
    except OSError as exc:
        raise ScenarioError(f"{path}: cannot read ({exc.strerror})") from None


def _toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, float)):
        if isinstance(v, float) and math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    raise TypeError(f"cannot write {type(v).__name__} to TOML")


def dump_toml(doc: dict, header: str = "") -> str:
    """Write a scenario document (sections of scalars, lists, sub-tables)."""
    lines = [f"# {ln}" for ln in header.splitlines()] + ([""] if header else [])

    def emit(name: str, body: dict) -> None:
        scalars = {k: v for k, v in body.items() if not isinstance(v, dict)}
        tables = {k: v for k, v in body.items() if isinstance(v, dict)}
        if scalars or not tables:
            lines.append(f"[{name}]")
            lines.extend(f"{k} = {_toml_value(v)}" for k, v in scalars.items())
            lines.append("")
        for k, v in tables.items():
            emit(f"{name}.{k}", v)

    for section, body in doc.items():
        emit(section, body)
    return "\n".join(lines)
