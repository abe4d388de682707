"""Message types for rosbags, registered from the interface package's own .msg files.

The .msg texts are read from the installed package (``share/feed_axis_sim/msg`` under the
environment's prefix, as rosidl installs them) or, in a source checkout, from ``msg_defs/msg``;
nothing is duplicated by hand. Bags written while the interfaces were a package of their own
(``feed_axis_msgs``) name their types with that package: :func:`current_type` maps them.
"""
from __future__ import annotations

import os
import sys
from functools import lru_cache
from pathlib import Path
from typing import Any, Mapping

from rosbags.typesys import Stores, get_types_from_msg, get_typestore
from rosbags.typesys.store import Typestore

from feed_axis_sim.bag.errors import BagError

__all__ = ["typestore", "msg_dir", "MSG_PACKAGE", "LEGACY_MSG_PACKAGE", "current_type", "BagTypes"]

MSG_PACKAGE = "feed_axis_sim"
LEGACY_MSG_PACKAGE = "feed_axis_msgs"


def current_type(msgtype: str) -> str:
    """``msgtype`` as the installed package names it: ``feed_axis_msgs/msg/X`` (an older bag's
    name for the same interface) is ``feed_axis_sim/msg/X``; every other name is itself."""
    pkg, sep, rest = msgtype.partition("/")
    return f"{MSG_PACKAGE}/{rest}" if sep and pkg == LEGACY_MSG_PACKAGE else msgtype


def msg_dir() -> Path:
    """The directory of the interface package's .msg files."""
    prefixes = [p for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p]
    prefixes.append(sys.prefix)
    for prefix in prefixes:
        d = Path(prefix) / "share" / MSG_PACKAGE / "msg"
        if d.is_dir():
            return d
    src = Path(__file__).resolve().parents[2] / "msg_defs" / "msg"
    if src.is_dir():
        return src
    raise BagError(f"cannot find the {MSG_PACKAGE} .msg files (install the interface package)")


@lru_cache(maxsize=1)
def typestore() -> Typestore:
    """The Kilted typestore plus the package's own interfaces."""
    ts = get_typestore(Stores.ROS2_KILTED)
    types: dict[str, Any] = {}
    for f in sorted(msg_dir().glob("*.msg")):
        types.update(get_types_from_msg(f.read_text(), f"{MSG_PACKAGE}/msg/{f.stem}"))
    ts.register(types)
    return ts


class BagTypes:
    """The typestore for each message type of a bag: the bag's own definition (its MCAP
    schema text) where it carries one, so a bag stays readable after a .msg file of the
    project changed; the project's typestore for a schema without text.

    Parameters
    ----------
    schemas : mapping
        Message type -> its ``.msg`` text in the bag (filled while the bag is read).
    """

    def __init__(self, schemas: Mapping[str, str]) -> None:
        self.schemas = schemas
        self.own = get_typestore(Stores.EMPTY)
        self.known: dict[str, Typestore] = {}

    def get(self, msgtype: str) -> Typestore:
        """The typestore that decodes ``msgtype``.

        Raises
        ------
        BagError
            The bag's definition of the type cannot be parsed.
        """
        ts = self.known.get(msgtype)
        if ts is None:
            text = self.schemas.get(msgtype, "")
            ts = typestore()
            if text:
                try:
                    self.own.register(get_types_from_msg(text, msgtype))
                    ts = self.own
                except Exception as err:  # noqa: BLE001 - a schema rosbags cannot parse
                    raise BagError(f"cannot parse the bag's definition of {msgtype}: {err}") from err
            self.known[msgtype] = ts
        return ts
