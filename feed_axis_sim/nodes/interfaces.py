"""The generated Python class of a message type named ``pkg/msg/Type``."""
from __future__ import annotations

import importlib

from feed_axis_sim.bag.typestore import current_type

__all__ = ["message_class"]


def message_class(msgtype: str) -> type:
    """The generated message class of ``pkg/msg/Name`` (an older bag's name of the suite's
    own interfaces mapped to the installed one, :func:`~feed_axis_sim.bag.typestore.current_type`).

    Raises
    ------
    ValueError
        Not a name of that form.
    ImportError, AttributeError
        The package's Python module, or the type in it, is not installed.
    """
    parts = current_type(msgtype).split("/")
    if len(parts) != 3 or not all(parts):
        raise ValueError(f"'{msgtype}' is not a message type name (pkg/msg/Type)")
    pkg, kind, name = parts
    cls: type = getattr(importlib.import_module(f"{pkg}.{kind}"), name)
    return cls
