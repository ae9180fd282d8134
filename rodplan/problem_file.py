"""Reading a problem file's YAML safely: bounded, strict, with messages that say what went wrong.

``yaml.safe_load`` alone builds no arbitrary objects, but it accepts three things a problem
file must not do:

* **Duplicate keys**: the last one silently wins (``seed`` written twice). Refused, naming the
  key and both lines.
* **Unbounded size**: a file of a few hundred bytes can name the same list through aliases
  (``&a`` / ``*a``) so often that expanding it (to check it, or to print it in an error
  message) takes all the memory; a file nested thousands deep ends in a RecursionError. The
  file is refused when it is larger than ``MAX_BYTES``, nested deeper than ``MAX_DEPTH``, or
  when its values, aliases expanded, number more than ``MAX_VALUES``. These bounds are far
  above any problem file (configs/ hold at most a few hundred values; an inline mesh of
  20,000 triangles is about 100,000 values; larger meshes belong in mesh files) and low
  enough that loading stays within seconds and a few hundred MB: values are counted on the
  parser's events before any is built, and aliases on the node graph before any is
  expanded.
* **Numbers YAML 1.1 reads as strings**: ``1e-12`` and ``1e1`` are strings to PyYAML (its float
  needs a dot); :func:`number_hint` adds that to an error message that found such a string.

Values in error messages are shown by :func:`short_repr`, which never expands more than a few
elements of a list, so a message is cheap whatever the value.
"""

from __future__ import annotations

import math
import numbers
import re
import reprlib

import yaml

from .errors import ProblemError

#: largest problem file read (bytes)
MAX_BYTES = 2 * 2**20
#: deepest nesting of lists and mappings
MAX_DEPTH = 64
#: most values (scalars, lists, mappings), every alias counted as often as it is used
MAX_VALUES = 200_000

_Loader = getattr(yaml, "CSafeLoader", yaml.SafeLoader)
#: a number YAML 1.2 reads as a float but YAML 1.1 (PyYAML) as a string: no dot, or no sign
#: in the exponent (``1e-12``, ``1e1``, ``1.5e3``, ``+2E5``)
_NUMBER_LIKE = re.compile(r"^[-+]?(\d+\.?\d*|\.\d+)[eE][-+]?\d+$")

_repr = reprlib.Repr()
_repr.maxlist = _repr.maxtuple = _repr.maxdict = _repr.maxset = 8
_repr.maxlevel = 3
_repr.maxstring = _repr.maxother = 60
_repr.maxlong = 40


def short_repr(value, limit: int = 80) -> str:
    """repr of a value for an error message: at most a few elements of each list, at most
    ``limit`` characters (ndarrays as lists)."""
    if hasattr(value, "tolist") and getattr(value, "size", 0) <= 64:
        value = value.tolist()
    text = _repr.repr(value)
    return text if len(text) <= limit else text[: limit - 3] + "..."


def number_hint(value) -> str:
    """'' or a note that a string in ``value`` looks like a number YAML 1.1 did not read as
    one (checks ``value`` and the first elements of a list)."""
    items = value[:16] if isinstance(value, (list, tuple)) else [value]
    for x in items:
        if isinstance(x, str) and _NUMBER_LIKE.match(x.strip()):
            return (f" (YAML reads {x!r} as a string: write a float with a dot and a signed "
                    f"exponent, e.g. {_as_yaml_float(x.strip())})")
    return ""


def _as_yaml_float(text: str) -> str:
    mant, _, exp = text.lower().partition("e")
    if "." not in mant:
        mant += ".0"
    elif mant.endswith("."):
        mant += "0"
    if exp[:1] not in "+-":
        exp = "+" + exp
    return f"{mant}e{exp}"


def finite_float(x) -> float | None:
    """x as a float if it is a real number (not a bool) that a float holds finitely, else
    None (also for integers too large for a float, whose conversion would overflow)."""
    if not isinstance(x, numbers.Real) or isinstance(x, bool):
        return None
    try:
        f = float(x)
    except (OverflowError, ValueError, TypeError):
        return None
    return f if math.isfinite(f) else None


def load_yaml(text: str, path: str):
    """The data of a problem file's text, or ProblemError (one line, naming ``path``)."""
    if len(text) > MAX_BYTES:
        raise ProblemError(f"{path}: the problem file is {len(text)} bytes, more than the "
                           f"{MAX_BYTES} a problem file may have (put large meshes in a mesh "
                           "file)")
    try:
        _check_events(text, path)
        loader = _Loader(text)
        try:
            node = loader.get_single_node()
            if node is None:
                return None
            _check_nodes(node, path)
            return loader.construct_document(node)
        finally:
            loader.dispose()
    except yaml.YAMLError as e:
        mark = getattr(e, "problem_mark", None)
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark else ""
        problem = getattr(e, "problem", None) or "syntax error"
        raise ProblemError(f"{path}: not valid YAML{where}: {problem}") from None


def _check_events(text: str, path: str) -> None:
    """Refuse nesting deeper than MAX_DEPTH and more than MAX_VALUES values as written, from
    the event stream, before any node is built (composing recurses once per level and costs
    far more per value than parsing)."""
    depth = values = 0
    for ev in yaml.parse(text, Loader=_Loader):
        if isinstance(ev, (yaml.SequenceStartEvent, yaml.MappingStartEvent)):
            depth += 1
            if depth > MAX_DEPTH:
                raise ProblemError(f"{path}: nested more than {MAX_DEPTH} deep "
                                   f"(line {_line(ev)})")
        elif isinstance(ev, (yaml.SequenceEndEvent, yaml.MappingEndEvent)):
            depth -= 1
            continue
        elif not isinstance(ev, (yaml.ScalarEvent, yaml.AliasEvent)):
            continue
        values += 1
        if values > MAX_VALUES:
            raise _too_many(path, _line(ev))


def _line(ev) -> int | str:
    return ev.start_mark.line + 1 if ev.start_mark else "?"


def _too_many(path: str, line) -> ProblemError:
    return ProblemError(f"{path}: holds more than {MAX_VALUES} values (aliases expanded; line "
                        f"{line}); a problem file may not be that large (put large meshes in "
                        "a mesh file)")


def _check_nodes(root, path: str) -> None:
    """Refuse duplicate keys, recursive aliases, and more than MAX_VALUES values with every
    alias expanded (counted on the node graph, each node once: linear in the file)."""
    size: dict[int, int] = {}
    stack = [(root, False)]
    on_path: set[int] = set()
    while stack:
        node, done = stack.pop()
        key = id(node)
        if done:
            on_path.discard(key)
            children = _children(node)
            size[key] = 1 + sum(size[id(c)] for c in children)
            if size[key] > MAX_VALUES:
                raise _too_many(path, node.start_mark.line + 1)
            continue
        if key in size:
            continue
        if key in on_path:
            raise ProblemError(f"{path}: a recursive alias at line {node.start_mark.line + 1}")
        if isinstance(node, yaml.MappingNode):
            _check_duplicate_keys(node, path)
        on_path.add(key)
        stack.append((node, True))
        stack.extend((c, False) for c in _children(node) if id(c) not in size)


def _children(node) -> list:
    if isinstance(node, yaml.SequenceNode):
        return list(node.value)
    if isinstance(node, yaml.MappingNode):
        return [x for kv in node.value for x in kv]
    return []


def _check_duplicate_keys(node, path: str) -> None:
    seen: dict[tuple, int] = {}
    for k, _ in node.value:
        if not isinstance(k, yaml.ScalarNode) or k.tag == "tag:yaml.org,2002:merge":
            continue
        line = k.start_mark.line + 1
        ident = (k.tag, k.value)
        if ident in seen:
            raise ProblemError(f"{path}: duplicate key {k.value!r} at lines {seen[ident]} and "
                               f"{line} (each key may appear once)")
        seen[ident] = line
