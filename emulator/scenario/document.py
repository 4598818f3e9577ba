"""A YAML scenario file as plain data that remembers where each value came from.

:func:`load` parses with PyYAML's safe composer and builds dicts, lists and
scalars, recording the line of every key path, so that validation can say
``scenarios/x.yaml:12: faults[1].start: -2: expected a time >= 0 s``.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from pathlib import Path

import yaml

Path_ = tuple[str | int, ...]


class ScenarioError(ValueError):
    """A scenario (or campaign) file that cannot be run; the message names file, line and key."""


def path_text(path: Path_) -> str:
    """``faults[1].start`` for ('faults', 1, 'start'); ``(top level)`` for ()."""
    out = ""
    for part in path:
        out += f"[{part}]" if isinstance(part, int) else (f".{part}" if out else str(part))
    return out or "(top level)"


@dataclass
class Document:
    """Parsed data of one file and the line of each key path."""

    file: Path
    data: object
    lines: dict[Path_, int] = field(default_factory=dict)
    #: Parts of the data that came from another file (a campaign's fault added to a scenario):
    #: key path -> (that file, its line, the key path there). Errors under such a path name those.
    origins: dict[Path_, tuple[Path, int, Path_]] = field(default_factory=dict)

    def line(self, path: Path_) -> int:
        """The line of ``path``, or of its nearest ancestor that has one."""
        while path not in self.lines and path:
            path = path[:-1]
        return self.lines.get(path, 1)

    def where(self, path: Path_) -> tuple[Path, int, Path_]:
        """The file, line and key path that ``path`` came from."""
        for k in range(len(path), 0, -1):
            if path[:k] in self.origins:
                file, line, there = self.origins[path[:k]]
                return file, line, (*there, *path[k:])
        return self.file, self.line(path), path

    def error(self, path: Path_, message: str) -> ScenarioError:
        file, line, shown = self.where(path)
        return ScenarioError(f"{file}:{line}: {path_text(shown)}: {message}")

    def relative(self, name: str) -> Path:
        """A file named in the scenario, relative to the scenario's folder."""
        p = Path(name)
        return p if p.is_absolute() else self.file.parent / p


def _build(node: yaml.Node, path: Path_, lines: dict[Path_, int], file: Path) -> object:
    lines[path] = node.start_mark.line + 1
    if isinstance(node, yaml.MappingNode):
        out: dict[str, object] = {}
        for key_node, value_node in node.value:
            key = _scalar(key_node) if isinstance(key_node, yaml.ScalarNode) else None
            if not isinstance(key, str):
                raise ScenarioError(
                    f"{file}:{key_node.start_mark.line + 1}: {path_text(path)}: key {key!r}: expected a name"
                )
            if key in out:
                raise ScenarioError(
                    f"{file}:{key_node.start_mark.line + 1}: {path_text((*path, key))}: given twice"
                )
            out[key] = _build(value_node, (*path, key), lines, file)
            lines[(*path, key)] = key_node.start_mark.line + 1  # a key's line, also for a block value
        return out
    if isinstance(node, yaml.SequenceNode):
        return [_build(item, (*path, i), lines, file) for i, item in enumerate(node.value)]
    return _scalar(node)


class Loader(yaml.SafeLoader):
    """PyYAML's safe loader, with YAML 1.2's numbers: ``8e0``, ``1e-3``, ``2.5E+2`` are floats. PyYAML
    follows YAML 1.1, whose floats need a dot before the exponent, and read ``8e0`` as text."""


Loader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"^[-+]?(?:[0-9][0-9_]*(?:\.[0-9_]*)?|\.[0-9_]+)[eE][-+]?[0-9]+$"),
    list("-+0123456789."),
)


def _scalar(node: yaml.Node) -> object:
    """A scalar as YAML's safe schema types it (int, float, bool, null, str)."""
    return yaml.constructor.SafeConstructor().construct_object(node, deep=True)


def parse(text: str, file: Path) -> Document:
    """The document of ``text`` (the contents of ``file``)."""
    try:
        node = yaml.compose(text, Loader=Loader)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        line = mark.line + 1 if mark is not None else 1
        problem = getattr(exc, "problem", None) or str(exc)
        raise ScenarioError(f"{file}:{line}: not valid YAML: {problem}") from None
    if node is None:
        raise ScenarioError(f"{file}:1: the file is empty")
    lines: dict[Path_, int] = {}
    data = _build(node, (), lines, file)
    return Document(file, data, lines)


def load(file: str | Path) -> Document:
    path = Path(file)
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise ScenarioError(f"{path}: cannot read: {exc}") from None
    return parse(text, path)
