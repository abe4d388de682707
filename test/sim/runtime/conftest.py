"""The runtime tests' clock: advanced by hand, the injected clock [ns] of sim.runtime."""
from __future__ import annotations

import pytest


class FakeClock:
    def __init__(self, ns: int = 1_000_000_000) -> None:
        self.ns = ns

    def __call__(self) -> int:
        return self.ns

    def advance(self, seconds: float) -> None:
        self.ns += int(round(seconds * 1e9))


@pytest.fixture
def clock() -> FakeClock:
    """A clock at 1 s, advanced by the test."""
    return FakeClock()
