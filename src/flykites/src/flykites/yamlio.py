"""YAML loading that remembers line numbers, so errors can name them."""

from typing import Any, Dict, Tuple

import yaml

from .errors import InputError

KeyPath = Tuple[Any, ...]


def load_yaml(path: str) -> Tuple[Any, Dict[KeyPath, int]]:
    """Load a YAML file.

    Returns:
        (data, lines): the plain Python data, and a map from a key path
        (e.g. ``("tasks", 2, "priority")``) to the 1-based line of that value.

    Raises:
        InputError: unreadable file or YAML syntax error (with its line).
    """
    try:
        with open(path, "r", encoding="utf-8") as handle:
            text = handle.read()
    except OSError as exc:
        raise InputError(path, f"cannot read file ({exc.strerror})") from None
    except UnicodeDecodeError:
        raise InputError(path, "not a text file (expected YAML)") from None
    try:
        node = yaml.compose(text, Loader=yaml.SafeLoader)
        data = yaml.safe_load(text)
    except yaml.MarkedYAMLError as exc:
        line = exc.problem_mark.line + 1 if exc.problem_mark else None
        raise InputError(path, f"invalid YAML: {exc.problem}", line=line) from None
    except yaml.YAMLError as exc:
        raise InputError(path, f"invalid YAML: {exc}") from None
    except RecursionError:
        raise InputError(path, "YAML nested too deeply") from None
    lines: Dict[KeyPath, int] = {}
    if node is not None:
        try:
            _collect_lines(node, (), lines)
        except RecursionError:
            raise InputError(path, "YAML nested too deeply") from None
    return data, lines


def _collect_lines(node: yaml.Node, prefix: KeyPath, lines: Dict[KeyPath, int]) -> None:
    lines[prefix] = node.start_mark.line + 1
    if isinstance(node, yaml.MappingNode):
        for key_node, value_node in node.value:
            key = key_node.value
            lines[prefix + (key,)] = key_node.start_mark.line + 1
            _collect_lines(value_node, prefix + (key,), lines)
            lines[prefix + (key,)] = key_node.start_mark.line + 1
    elif isinstance(node, yaml.SequenceNode):
        for index, item in enumerate(node.value):
            _collect_lines(item, prefix + (index,), lines)


def line_of(lines: Dict[KeyPath, int], path: KeyPath) -> int:
    """The line of ``path`` or of its nearest recorded ancestor (1 if none)."""
    while path:
        if path in lines:
            return lines[path]
        path = path[:-1]
    return lines.get((), 1)
