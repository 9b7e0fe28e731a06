"""Composing a scenario from layers: ``extends`` (base files) and command-line overrides.

A scenario is built from layers, each a YAML mapping, applied in order by :func:`merge`:

1. the bases named by ``extends:`` (a path, or a list of paths applied in order, each relative
   to the folder of the file that names it; a base may extend further files),
2. the file itself,
3. the ``KEY=VALUE`` overrides of the command line (:func:`parse_overrides`), in the order
   given.

Merge rules, the same for every field present or future: mappings merge key by key at every
depth; any other value (a number, a string, a list) replaces the one below it whole (a list
is never merged element by element); ``null`` removes the key below it, so the field takes
its documented default (a required field is then missing).

Every key path remembers the layer that set it last (:class:`Layers.origins`), so a
validation error can say that a bad value came from a base file or from the command line.
"""

from __future__ import annotations

import copy
import re
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from hpfcan.errors import ConfigError

__all__ = [
    "EXTENDS_KEY",
    "MAX_EXTENDS_DEPTH",
    "MAX_EXTENDS_FILES",
    "Override",
    "Layers",
    "merge",
    "parse_overrides",
    "split_values",
    "apply_override",
    "resolve_extends",
]

#: The key of a scenario that names its base file(s).
EXTENDS_KEY = "extends"
#: Longest chain of files, the scenario itself included (a extends b extends c ...).
MAX_EXTENDS_DEPTH = 16
#: Most files one scenario may be built from (each read once, at most 1 MB).
MAX_EXTENDS_FILES = 64
_KEY = re.compile(r"[A-Za-z_][A-Za-z0-9_]*(?:\.[A-Za-z_][A-Za-z0-9_]*)*")

KeyPath = tuple[str, ...]


@dataclass(frozen=True)
class Override:
    """One ``KEY=VALUE`` of the command line: the dotted key and its YAML-parsed value."""

    text: str
    path: KeyPath
    value: Any

    @property
    def key(self) -> str:
        """The dotted key, e.g. ``planner.gamma_floor_db``."""
        return ".".join(self.path)

    @property
    def origin(self) -> str:
        """How an error message names this override."""
        return f"the command line: {self.text}"


@dataclass
class Layers:
    """The merged scenario data and, for every key path, the layer that set it last."""

    data: dict[str, Any] = field(default_factory=dict)
    origins: dict[KeyPath, str] = field(default_factory=dict)
    #: every file read, the extending file last (bases first, in merge order)
    files: list[str] = field(default_factory=list)

    def origin_of(self, path: Sequence[Any]) -> str | None:
        """The layer that set `path` or its nearest ancestor (list indices are skipped)."""
        keys = tuple(part for part in path if isinstance(part, str))
        for end in range(len(keys), 0, -1):
            if keys[:end] in self.origins:
                return self.origins[keys[:end]]
        return None


def merge(layers: Layers, overlay: dict[str, Any], origin: str, prefix: KeyPath = ()) -> None:
    """Lay `overlay` over ``layers.data`` in place (the module's merge rules)."""
    target = layers.data
    for key in prefix:
        target = target[key]
    for key, value in overlay.items():
        path = (*prefix, key)
        if value is None:
            target.pop(key, None)
            _forget(layers.origins, path)
            layers.origins[path] = origin
        elif isinstance(value, dict):
            if not isinstance(target.get(key), dict):
                target[key] = {}
                _forget(layers.origins, path)
                layers.origins[path] = origin
            merge(layers, value, origin, path)
        else:
            target[key] = copy.deepcopy(value)
            _forget(layers.origins, path)
            layers.origins[path] = origin


def _forget(origins: dict[KeyPath, str], path: KeyPath) -> None:
    for known in [p for p in origins if p[: len(path)] == path]:
        del origins[known]


def parse_overrides(texts: Sequence[str], parse_value: Callable[[str], Any]) -> list[Override]:
    """``KEY=VALUE`` strings as overrides; VALUE is read by `parse_value` (YAML).

    Refused with one message each: no ``=``, a malformed key, ``extends``, an empty value, a
    key given twice, and a key together with one of its parents (``planner=...`` and
    ``planner.step_m=...``: which would win is not obvious).
    """
    overrides: list[Override] = []
    for text in texts:
        key, sep, raw = text.partition("=")
        key = key.strip()
        where = f"{text!r} (command line)"
        if not sep:
            raise ConfigError(
                f"{where}: an override is KEY=VALUE with a dotted KEY, e.g. "
                "planner.gamma_floor_db=-20"
            )
        if not _KEY.fullmatch(key):
            raise ConfigError(
                f"{where}: {key!r} is no dotted key (names of letters, digits and _ joined by "
                "'.'; list elements cannot be addressed, give the whole list)"
            )
        path = tuple(key.split("."))
        if path[0] == EXTENDS_KEY:
            raise ConfigError(
                f"{where}: extends is set in the scenario file, not on the command line"
            )
        if not raw.strip():
            raise ConfigError(f"{where}: {key} has no value (write {key}=null to remove it)")
        try:
            value = parse_value(raw)
        except ConfigError as err:
            raise ConfigError(f"{where}: {key}: the value is not valid YAML: {err}") from None
        for earlier in overrides:
            if earlier.path == path:
                raise ConfigError(f"{where}: {key} is given twice ({earlier.text!r} too); keep one")
            shorter, longer = sorted((earlier.path, path), key=len)
            if longer[: len(shorter)] == shorter:
                raise ConfigError(
                    f"{where}: overlaps {earlier.text!r} ({'.'.join(shorter)} holds "
                    f"{'.'.join(longer)}); give one of them"
                )
        overrides.append(Override(text, path, value))
    return overrides


def apply_override(layers: Layers, override: Override) -> None:
    """Lay one override over ``layers.data``; a key path through a list or a value is refused."""
    node: Any = layers.data
    for depth, key in enumerate(override.path[:-1]):
        where = ".".join(override.path[: depth + 1])
        child = node.get(key)
        if child is None:
            break  # the section is absent: the override creates it
        if isinstance(child, list):
            raise ConfigError(
                f"{override.key} (from {override.origin}): {where} is a list, and a dotted key "
                f"cannot reach into a list element; give the whole list, e.g. {where}=[...]"
            )
        if not isinstance(child, dict):
            raise ConfigError(
                f"{override.key} (from {override.origin}): {where} is a single value "
                f"({child!r}), not a section with fields"
            )
        node = child
    nested: Any = override.value
    for key in reversed(override.path):
        nested = {key: nested}
    merge(layers, nested, override.origin)


def split_values(text: str) -> list[str]:
    """``V1,V2,...`` split at the commas outside brackets and quotes (``[a,b],c`` is 2 values)."""
    values, depth, quote, start = [], 0, "", 0
    for index, char in enumerate(text):
        if quote:
            quote = "" if char == quote else quote
        elif char in "'\"":
            quote = char
        elif char in "[{":
            depth += 1
        elif char in "]}":
            depth -= 1
        elif char == "," and depth == 0:
            values.append(text[start:index].strip())
            start = index + 1
    values.append(text[start:].strip())
    return values


def resolve_extends(
    path: Path,
    read_mapping: Callable[[Path], dict[str, Any]],
    data: dict[str, Any] | None = None,
    label: str | None = None,
) -> Layers:
    """The merged layers of the scenario file `path`: its bases (recursively), then the file.

    `read_mapping` reads one file into a mapping (raising ConfigError naming it); `data`, when
    given, is the file's content already read, and `label` how messages name it. The files
    are merged in order bases first, depth first, each file once (a base shared by two bases
    is applied where it first appears). A cycle is refused naming the chain, a missing base
    naming the file that extends it.
    """
    path = Path(path)
    ordered: list[tuple[Path, dict[str, Any]]] = []
    _collect(path, read_mapping, (), ordered, data)
    layers = Layers()
    for file, content in ordered:
        name = label if label is not None and file == path else str(file)
        merge(layers, content, name)
        layers.files.append(name)
    return layers


def _collect(path, read_mapping, chain: tuple[Path, ...], ordered: list, data=None) -> None:
    resolved = path.resolve()
    if resolved in chain:
        names = " -> ".join(str(p) for p in (*chain, resolved))
        raise ConfigError(f"{path}: extends forms a cycle: {names}")
    if len(chain) >= MAX_EXTENDS_DEPTH:
        raise ConfigError(f"{path}: extends chain longer than {MAX_EXTENDS_DEPTH} files")
    if any(file.resolve() == resolved for file, _ in ordered):
        return
    if len(ordered) >= MAX_EXTENDS_FILES:
        raise ConfigError(f"{path}: a scenario built from more than {MAX_EXTENDS_FILES} files")
    data = dict(read_mapping(path) if data is None else data)
    bases = data.pop(EXTENDS_KEY, None)
    if isinstance(bases, str):
        bases = [bases]
    if not (
        bases is None
        or (isinstance(bases, list) and bases and all(isinstance(b, str) and b for b in bases))
    ):
        raise ConfigError(
            f"{path}: extends: give a file name or a non-empty list of file names, got {bases!r}"
        )
    for base in bases or []:
        base_path = path.parent / base
        if not base_path.exists():
            raise ConfigError(
                f"{path}: extends: {base}: no such file (looked for {base_path}; a relative "
                "path is resolved against the folder of the file that extends it)"
            )
        _collect(base_path, read_mapping, (*chain, resolved), ordered)
    ordered.append((path, data))
