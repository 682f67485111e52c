"""YAML loading that remembers line numbers, so errors can name them.

The loader is PyYAML's safe one with three changes for hand-written parameter
files: numbers such as ``1e-3`` or ``6e1`` are floats (YAML 1.1 reads them as
text, YAML 1.2 and every other tool as numbers); a key given twice is an error
instead of the last one silently winning; and aliases (``*name``) are refused,
since none of the project's files needs them and nested ones can expand
exponentially ("billion laughs").
"""

import re
from typing import Any, Dict, Tuple

import yaml

from .errors import InputError

KeyPath = Tuple[Any, ...]

_EXPONENT_FLOAT = re.compile(r"^[-+]?[0-9][0-9_]*(?:\.[0-9_]*)?[eE][-+]?[0-9]+$")


class _Loader(yaml.SafeLoader):
    """SafeLoader with exponent floats and duplicate keys refused (see the module docstring)."""

    def construct_mapping(self, node, deep=False):
        first: Dict[Any, int] = {}
        for key_node, _ in node.value:
            key = self.construct_object(key_node, deep=deep)
            try:
                hash(key)
            except TypeError:
                continue            # the base class reports an unhashable key
            if key in first:
                raise yaml.constructor.ConstructorError(
                    None, None, f"key {key!r} given twice (first on line {first[key]})", key_node.start_mark)
            first[key] = key_node.start_mark.line + 1
        return super().construct_mapping(node, deep=deep)


_Loader.add_implicit_resolver("tag:yaml.org,2002:float", _EXPONENT_FLOAT, list("-+0123456789"))


def _refuse_aliases(text: str) -> None:
    for event in yaml.parse(text, Loader=_Loader):
        if isinstance(event, yaml.AliasEvent):
            raise yaml.composer.ComposerError(None, None, "aliases (*name) are not supported; write the value out",
                                              event.start_mark)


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
        _refuse_aliases(text)
        node = yaml.compose(text, Loader=_Loader)
        data = yaml.load(text, Loader=_Loader)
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
