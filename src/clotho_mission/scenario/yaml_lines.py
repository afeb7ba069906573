"""YAML with line numbers: the parsed document, the line of every key, duplicate keys."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import yaml

from clotho_mission.errors import InputError, Problem, ScenarioError
from clotho_mission.scenario.messages import Loc, key_path
from clotho_mission.scenario.problems import Problems


def read_yaml_file(path: str | Path, error: type[InputError], what: str) -> tuple[Any, Problems]:
    """The document in ``path`` and its problems so far (duplicate keys), lines known.

    A file that cannot be read or is not YAML raises ``error`` at once; ``what`` names the kind
    of file expected (``"a scenario file"``).
    """
    name = str(path)
    try:
        text = Path(path).read_text(encoding="utf-8")
    except FileNotFoundError:
        raise error.single(name, "", "file not found") from None
    except IsADirectoryError:
        raise error.single(name, "", f"expected {what}, got a directory") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise error.single(name, "", f"cannot read: {exc}") from None
    raw, lines, duplicates = parse_yaml(text, name, error)
    problems = Problems(name, lines)
    for problem, line in duplicates:
        problems.add(problem, line)
    return raw, problems


def parse_yaml(
    text: str, name: str, error: type[InputError] = ScenarioError
) -> tuple[Any, dict[Loc, int], list[tuple[Problem, int]]]:
    """The document, a map from key path to line (1-based), and duplicate-key problems.

    A document that is not YAML raises ``error`` naming ``file:line`` and the column.
    """
    loader_cls = getattr(yaml, "CSafeLoader", yaml.SafeLoader)
    try:
        loader = loader_cls(text)
        try:
            node = loader.get_single_node()
            lines: dict[Loc, int] = {}
            duplicates: list[tuple[Problem, int]] = []
            if node is not None:
                # before construction: constructing flattens `<<` merge keys into the nodes
                walk_nodes(node, (), lines, duplicates, name)
            data = loader.construct_document(node) if node is not None else None
        finally:
            loader.dispose()
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None) or getattr(exc, "context_mark", None)
        reason = getattr(exc, "problem", None) or str(exc).splitlines()[0]
        context = getattr(exc, "context", None)
        if context:
            reason = f"{reason} ({context})"
        where = f"{name}:{mark.line + 1}" if mark is not None else name
        column = f" at column {mark.column + 1}" if mark is not None else ""
        raise error([Problem(where, "", f"not valid YAML{column}: {reason}")]) from None
    return data, lines, duplicates


def walk_nodes(
    node: yaml.Node,
    loc: Loc,
    lines: dict[Loc, int],
    problems: list[tuple[Problem, int]],
    name: str,
) -> None:
    lines.setdefault(loc, node.start_mark.line + 1)
    if isinstance(node, yaml.MappingNode):
        seen: dict[str, int] = {}
        for key_node, value_node in node.value:
            if key_node.tag == "tag:yaml.org,2002:merge":
                continue
            key = str(key_node.value)
            line = key_node.start_mark.line + 1
            if key_node.tag != "tag:yaml.org,2002:str":
                message = f"expected a key that is a name, got {key_node.value or 'null'}"
                problems.append((Problem(name, key_path(loc), message + f" (line {line})"), line))
                continue
            if key in seen:
                message = (
                    f"duplicate key (first on line {seen[key]}); YAML would silently keep "
                    f"only the last one (line {line})"
                )
                problems.append((Problem(name, key_path(loc + (key,)), message), line))
            else:
                seen[key] = line
            lines[loc + (key,)] = line
            walk_nodes(value_node, loc + (key,), lines, problems, name)
    elif isinstance(node, yaml.SequenceNode):
        for index, item in enumerate(node.value):
            walk_nodes(item, loc + (index,), lines, problems, name)
