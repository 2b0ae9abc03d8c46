"""A job's output pattern: ``out/{scene}/{preset}-seed{seed:03d}.exr``, and nothing more.

A job file is data, never code. Python's ``str.format`` would let a pattern reach attributes and
items of the values (``{scene.__class__}``), convert them (``{seed!r}``) and pad them to any width
(``{seed:>99999}``). Here a field is a documented name with an optional format spec of bounded
width and precision; everything else is refused in one line that names the pattern.

Values put into a path are one path component each: ``/`` and ``\\`` in them become ``_``, so
a ``-D`` value such as ``../../x`` names a file inside the folder the pattern names instead of
moving it out. A value that would still make a ``..`` component (one made only of dots) is
refused. See ``docs/bad-input.md``.
"""

from __future__ import annotations

import os
import re
from collections.abc import Mapping
from pathlib import Path

from metric_core import closest_name

#: The placeholders every job has (a ``-D`` name is one too).
PLACEHOLDERS = ("scene", "scene_dir", "preset", "threshold", "seed", "defines", "sensor", "index")

#: Widest field and most digits after the point a spec may ask for: enough for any name and
#: number in a file name, and no way to make a line of a hundred thousand characters.
MAX_WIDTH = 64
MAX_PRECISION = 12

_FIELD = re.compile(r"\{([^{}]*)\}")
_NAME = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")
# [[fill]align][sign][z][#][0][width][grouping][.precision][type] (Python's format mini-language)
_SPEC = re.compile(
    r"(?:[^{}]?[<>^=])?[+\- ]?z?#?0?(?P<width>\d+)?[,_]?"
    r"(?:\.(?P<precision>\d+))?[bcdeEfFgGnosxX%]?"
)


class _PatternError(ValueError):
    pass


def _component(value) -> str:
    """``value`` as text that stays one path component (separators become ``_``)."""
    return str(value).replace("/", "_").replace("\\", "_")


def _field(inner: str, values: Mapping, pattern: str, source: str) -> str:
    name, _, spec = inner.partition(":")
    valid = list(PLACEHOLDERS) + sorted(set(values) - set(PLACEHOLDERS))
    if not _NAME.fullmatch(name):
        raise _PatternError(
            f"{source}: output pattern '{pattern}' has the field '{{{inner}}}': a field is a "
            f"placeholder name ({', '.join(valid)}) with an optional format spec such as "
            f"{{seed:03d}}, nothing else (no attributes, items or conversions)"
        )
    if name not in values:
        raise _PatternError(
            f"{source}: output pattern '{pattern}' has unknown placeholder '{{{name}}}'"
            f"{closest_name(name, valid)} (valid: {', '.join(valid)})"
        )
    match = _SPEC.fullmatch(spec)
    if (
        match is None
        or int(match["width"] or 0) > MAX_WIDTH
        or int(match["precision"] or 0) > MAX_PRECISION
    ):
        raise _PatternError(
            f"{source}: output pattern '{pattern}': '{{{inner}}}' has a bad format spec "
            f"'{spec[:40]}' (e.g. {{seed:03d}}, {{threshold:.3}}; width at most {MAX_WIDTH}, "
            f"precision at most {MAX_PRECISION})"
        )
    try:
        return _component(format(values[name], spec))
    except (ValueError, TypeError) as exc:
        raise _PatternError(
            f"{source}: output pattern '{pattern}': '{{{inner}}}' does not "
            f"fit {name} = {str(values[name])[:40]!r} ({exc})"
        ) from None


def named_folder(pattern: str) -> str:
    """The folder a pattern names before its first field: ``out/run`` for ``out/run/{seed}.exr``."""
    literal = _FIELD.split(pattern.replace("{{", "\0").replace("}}", "\0"), maxsplit=1)[0]
    head, _, _ = literal.replace("\0", "{").rpartition("/")
    return head


def substitute(pattern: str, values: Mapping, *, source: str) -> str:
    """``pattern`` with its fields filled from ``values`` (see the module docstring).

    ``{{`` and ``}}`` stand for literal braces. Raises ValueError (one line naming ``source``
    and the pattern) for a field that is not a documented name with a bounded spec, a lone
    brace, or a value that does not fit its spec.
    """
    out = []
    pos = 0
    for match in re.finditer(r"\{\{|\}\}|\{([^{}]*)\}|[{}]", pattern):
        out.append(pattern[pos : match.start()])
        token = match.group(0)
        if token in ("{{", "}}"):
            out.append(token[0])
        elif token in ("{", "}"):
            raise _PatternError(
                f"{source}: output pattern '{pattern}' has a lone '{token}' "
                f"(write {token * 2} for a literal brace)"
            )
        else:
            out.append(_field(match.group(1), values, pattern, source))
        pos = match.end()
    out.append(pattern[pos:])
    return "".join(out)


def output_path(pattern: str, values: Mapping, *, base: Path, source: str) -> Path:
    """The absolute output of one job: the filled pattern, relative to ``base``.

    Refuses (one line) a pattern that is empty or does not end in ``.exr``, and values that
    would move the output out of the folder the pattern names (a ``..`` made by a value).
    """
    if not pattern.strip():
        raise ValueError(
            f"{source}: the output pattern is empty: give one such as "
            f"'out/{{scene}}-{{seed}}.exr', or leave it out for the default"
        )
    text = substitute(pattern, values, source=source)
    if not text.lower().endswith(".exr"):
        raise ValueError(f"{source}: output pattern '{pattern}' must end in .exr")
    if pattern.startswith("~"):  # the pattern's own ~, never one a value brought
        text = os.path.expanduser(text)
        folder = os.path.expanduser(named_folder(pattern))
    else:
        folder = named_folder(pattern)
    out = Path(os.path.normpath(base / text))
    root = Path(os.path.normpath(base / folder))
    if not out.is_relative_to(root) or out == root:
        raise ValueError(
            f"{source}: output pattern '{pattern}' gives {text}, outside the folder "
            f"it names ({root}): a value made of dots ('..') would move it there; "
            f"rename the value or put the field inside a file name"
        )
    return out
