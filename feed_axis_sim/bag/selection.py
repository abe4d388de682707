"""Which topics a recording takes, as ``ros2 bag record`` selects them: by name
(``--topics``), by regular expression (``--regex``), less those matching
``--exclude-regex``; a regular expression matches anywhere in the name (``re.search``, as
rosbag2's ``std::regex_search``), and hidden topics (a name part starting with ``_``) only
when named."""
from __future__ import annotations

import re
from dataclasses import dataclass
from typing import Any, Iterable

__all__ = ["TopicSelection", "absolute_namespace", "resolve", "records_at_start"]


def absolute_namespace(namespace: str) -> str:
    """``namespace`` as a node reports it without its trailing ``/``: ``/cell1`` for ``cell1``
    or ``/cell1/``, ``""`` for the root."""
    return "/" + namespace.strip("/") if namespace.strip("/") else ""


def resolve(name: str, namespace: str) -> str:
    """The absolute name of ``name``: as given when absolute, else in ``namespace``."""
    if name.startswith("/"):
        return name
    return f"{namespace.rstrip('/')}/{name}"


def _hidden(topic: str) -> bool:
    return any(part.startswith("_") for part in topic.split("/"))


@dataclass(frozen=True)
class TopicSelection:
    """The recording's topic filter.

    Parameters
    ----------
    names : tuple of str
        Absolute topic names recorded whenever they exist.
    regex : str
        Also any topic whose name contains a match ('' = none).
    exclude_regex : str
        Never a topic whose name contains a match ('' = none), named ones included.
    """

    names: tuple[str, ...]
    regex: str = ""
    exclude_regex: str = ""

    @classmethod
    def from_params(cls, recording: Any, namespace: str) -> "TopicSelection":
        """From :class:`feed_axis_sim.params.RecordingParams`, relative names resolved in ``namespace``."""
        return cls(tuple(resolve(t, namespace) for t in recording.topics if t), recording.regex,
                   recording.exclude_regex)

    def selects(self, topic: str) -> bool:
        """``topic`` (absolute) is recorded."""
        if self.exclude_regex and re.search(self.exclude_regex, topic):
            return False
        if topic in self.names:
            return True
        return bool(self.regex) and not _hidden(topic) and re.search(self.regex, topic) is not None

    @property
    def open_ended(self) -> bool:
        """Topics beyond the named ones may appear (the graph is watched for the whole run)."""
        return bool(self.regex)

    def only(self, topics: Iterable[str]) -> bool:
        """Nothing but ``topics`` (absolute) can be recorded: no regular expression, every
        name among them."""
        own = set(topics)
        return not self.open_ended and all(n in own for n in self.names)


def records_at_start(recording: Any, topic: str, namespace: str) -> bool:
    """The recorder subscribes to the suite's stream ``topic`` (relative) at start: named in
    ``recording.topics`` and not excluded (its writer waits for that reader)."""
    return topic in recording.topics and TopicSelection.from_params(recording, namespace).selects(
        resolve(topic, namespace))
