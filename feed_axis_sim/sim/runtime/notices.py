"""What a node has to say about its run: warnings (logged once per key), faults, inputs
rejected at its edge; the last few of each for /diagnostics."""
from __future__ import annotations

__all__ = ["KEPT", "Notices"]

#: warnings and faults kept for /diagnostics
KEPT = 10


class Notices:
    """A node's warnings, faults and rejection counts."""

    def __init__(self) -> None:
        self.warnings: list[str] = []
        self.faults: list[str] = []
        self.rejections: dict[str, int] = {}
        self._warned: set[str] = set()

    def warn(self, key: str | None, text: str) -> bool:
        """Keep warning ``text``; True when it is to be logged (once per ``key``, always for None)."""
        first = key is None or key not in self._warned
        if key is not None:
            self._warned.add(key)
        self.warnings.append(text)
        del self.warnings[:-KEPT]
        return first

    def fault(self, text: str) -> None:
        """Keep fault ``text``."""
        self.faults.append(text)
        del self.faults[:-KEPT]

    def clear_fault(self, text: str) -> bool:
        """A fault no longer holds (an acknowledged alarm): True if it was kept."""
        if text in self.faults:
            self.faults.remove(text)
            return True
        return False

    def reject(self, topic: str, reason: str) -> tuple[str, str]:
        """An incoming sample of ``topic`` dropped for ``reason``: counted per topic and kind
        (the reason up to its first colon); returns (key, warning text)."""
        key = f"rejected {topic} ({reason.split(':')[0]})"
        self.rejections[key] = self.rejections.get(key, 0) + 1
        return key, f"{key}: {reason}"
