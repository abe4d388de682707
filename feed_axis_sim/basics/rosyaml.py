"""YAML as ROS 2 reads it (rcl's parameter parser): the dialect of the parameter files and of
the run descriptions a bag carries.

Floats as YAML 1.2 and rcl read them (``1e-3`` is a float), the booleans rcl knows (``y``,
``n`` too), and a mapping key never a boolean (``y:`` stays the string "y").
"""
from __future__ import annotations

import re
from typing import Any

import yaml

__all__ = ["RosYamlError", "load_ros_yaml"]


class RosYamlError(ValueError):
    """Text that is not YAML; ``str()`` names the source and where."""


class _Loader(yaml.SafeLoader):  # type: ignore[misc]  # PyYAML ships no type stubs here
    """SafeLoader that reads floats the way rcl's parser (and YAML 1.2) does."""


_FLOAT_RE = re.compile(r"""^[-+]?(?:
      [0-9][0-9_]*\.[0-9_]*(?:[eE][-+]?[0-9]+)?
    | \.[0-9_]+(?:[eE][-+]?[0-9]+)?
    | [0-9][0-9_]*[eE][-+]?[0-9]+
    | \.(?:inf|Inf|INF)
    | \.(?:nan|NaN|NAN))$""", re.X)
_Loader.yaml_implicit_resolvers = {
    k: [(tag, rx) for tag, rx in v if tag != "tag:yaml.org,2002:float"]
    for k, v in yaml.SafeLoader.yaml_implicit_resolvers.copy().items()
}
_Loader.add_implicit_resolver("tag:yaml.org,2002:float", _FLOAT_RE, list("-+0123456789."))
# rcl also reads y/Y/n/N as booleans (besides yes/no/on/off/true/false, which PyYAML reads
# too): resolve them the same way, so a bare `y` means the same to both readers
_BOOL_RE = re.compile(r"^(?:y|Y|n|N|yes|Yes|YES|no|No|NO|true|True|TRUE|false|False|FALSE|on|On|ON|off|Off|OFF)$")
_Loader.yaml_implicit_resolvers = {
    k: [(tag, rx) for tag, rx in v if tag != "tag:yaml.org,2002:bool"]
    for k, v in _Loader.yaml_implicit_resolvers.items()
}
_Loader.add_implicit_resolver("tag:yaml.org,2002:bool", _BOOL_RE, list("yYnNtTfFoO"))


def _bool(loader: yaml.SafeLoader, node: yaml.Node) -> bool:
    return loader.construct_scalar(node).lower() in ("y", "yes", "true", "on")


_Loader.add_constructor("tag:yaml.org,2002:bool", _bool)


def _mapping(loader: yaml.SafeLoader, node: yaml.MappingNode) -> dict[Any, Any]:
    # keys are parameter names for rcl: `y:` stays the string "y"
    for key_node, _ in node.value:
        if isinstance(key_node, yaml.ScalarNode) and key_node.tag == "tag:yaml.org,2002:bool":
            key_node.tag = "tag:yaml.org,2002:str"
    mapping: dict[Any, Any] = loader.construct_mapping(node)
    return mapping


_Loader.add_constructor("tag:yaml.org,2002:map", _mapping)


def load_ros_yaml(text: str, source: str = "<string>") -> Any:
    """The YAML document ``text`` (from ``source``, for the message) as rcl reads it.

    Raises
    ------
    RosYamlError
        Not YAML: the source, line and column, and the problem.
    """
    try:
        return yaml.load(text, Loader=_Loader)  # noqa: S506 - SafeLoader subclass
    except yaml.YAMLError as err:
        mark = getattr(err, "problem_mark", None)
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark else ""
        raise RosYamlError(f"{source}: invalid YAML{where}: {getattr(err, 'problem', None) or err}") from err
