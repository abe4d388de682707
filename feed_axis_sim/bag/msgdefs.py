"""Message definitions and type hashes of the types installed on the ROS package path.

A bag's schema of a type is its ``.msg`` text as installed, comments included, followed by
the text of every type it depends on, each after rosbag2's delimiter line of 80 ``=`` and
``MSG: pkg/Type`` (``rosbag2_cpp``'s ``LocalMessageDefinitionSource::get_full_text``:
dependencies depth first, each once, in sorted order per file). Files are looked up as
rosidl installs them, ``<prefix>/share/<pkg>/msg/<Type>.msg`` for every prefix of
``AMENT_PREFIX_PATH`` (then ``sys.prefix``); the type hash (``RIHS01_...``) is the one
rosidl writes beside it into ``<Type>.json``.
"""
from __future__ import annotations

import json
import os
import re
import sys
from functools import lru_cache
from pathlib import Path

__all__ = ["DELIMITER", "UnknownType", "msg_file", "full_text", "installed_hash", "prefixes"]

DELIMITER = "=" * 80 + "\n"
_TYPENAME = re.compile(r"^([a-zA-Z0-9_]+)/(?:msg/)?([a-zA-Z0-9_]+)$")
# rosbag2's MSG_FIELD_TYPE_REGEX: the type token at the start of a line
_FIELD_TYPE = re.compile(r"(?:^|\n)\s*([a-zA-Z0-9_/]+)(?:\[[^\]]*\])?\s+")
_PRIMITIVES = frozenset({"bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16",
                         "int32", "uint32", "int64", "uint64", "string"})
_MAX_DEPTH = 50


class UnknownType(LookupError):
    """A message type with no ``.msg`` file on the package path (the message names it)."""


def prefixes() -> list[Path]:
    """The install prefixes searched, in order."""
    out = [Path(p) for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p]
    out.append(Path(sys.prefix))
    return out


def _split(msgtype: str) -> tuple[str, str]:
    m = _TYPENAME.match(msgtype)
    if m is None:
        raise UnknownType(f"'{msgtype}' is not a message type name (pkg/msg/Type)")
    return m.group(1), m.group(2)


def msg_file(msgtype: str, suffix: str = ".msg") -> Path:
    """The installed ``share/<pkg>/msg/<Type>.msg`` of ``msgtype`` (or its ``suffix`` sibling).

    Raises
    ------
    UnknownType
        No prefix has it.
    """
    pkg, name = _split(msgtype)
    for prefix in prefixes():
        f = prefix / "share" / pkg / "msg" / f"{name}{suffix}"
        if f.is_file():
            return f
    if suffix == ".msg":
        from feed_axis_sim.bag.typestore import MSG_PACKAGE, msg_dir
        if pkg == MSG_PACKAGE:          # a source checkout: the interface package's own sources
            try:
                f = msg_dir() / f"{name}.msg"
            except Exception:  # noqa: BLE001 - BagError: no interface package at all
                f = Path()
            if f.is_file():
                return f
    raise UnknownType(f"no {name}{suffix} of {pkg} under share/{pkg}/msg on the package path "
                      f"({os.pathsep.join(str(p) for p in prefixes())})")


def _dependencies(text: str, pkg: str) -> list[str]:
    deps = set()
    for m in _FIELD_TYPE.finditer(text):
        t = m.group(1)
        if t in _PRIMITIVES:
            continue
        deps.add(t if "/" in t else f"{pkg}/{t}")
    return sorted(deps)


@lru_cache(maxsize=256)
def full_text(msgtype: str) -> str:
    """The schema text of ``msgtype`` as rosbag2 stores it (``ros2msg`` encoding).

    Raises
    ------
    UnknownType
        The type, or a type it depends on, is not installed.
    """
    seen: set[str] = set()

    def append(t: str, depth: int) -> str:
        if depth <= 0:
            raise UnknownType(f"{msgtype}: dependencies nested deeper than {_MAX_DEPTH}")
        pkg, name = _split(t)
        text = msg_file(f"{pkg}/msg/{name}").read_text()
        out = text
        for dep in _dependencies(text, pkg):
            key = dep.replace("/msg/", "/")
            if key not in seen:
                seen.add(key)
                out += "\n" + DELIMITER + f"MSG: {key}\n" + append(key, depth - 1)
        return out

    return append(msgtype, _MAX_DEPTH)


@lru_cache(maxsize=256)
def installed_hash(msgtype: str) -> str:
    """The RIHS01 hash rosidl generated for ``msgtype`` ("" without its ``.json``)."""
    try:
        data = json.loads(msg_file(msgtype, ".json").read_text())
    except (UnknownType, OSError, ValueError):
        return ""
    pkg, name = _split(msgtype)
    for entry in data.get("type_hashes", []):
        if entry.get("type_name") == f"{pkg}/msg/{name}":
            return str(entry.get("hash_string", ""))
    return ""
