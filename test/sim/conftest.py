"""Helpers of the schedule's tests: a compiled batch run against the stages tick by tick."""
from __future__ import annotations

from typing import Any, Callable

import numpy as np
import pytest

from feed_axis_sim.sim.schedule import TOPICS


def _assert_same_records(a: Any, b: Any) -> None:
    """Two batch results hold the same records, field for field and bit for bit (same types,
    same dtypes; a NaN of a foreign setpoint equals itself)."""
    for topic in TOPICS:
        ra, rb = a.records[topic], b.records[topic]
        assert len(ra) == len(rb), topic
        for i, (x, y) in enumerate(zip(ra, rb)):
            assert type(x) is type(y) and x.stamp_ns == y.stamp_ns, (topic, i)
            for f, vx in x.fields().items():
                vy = getattr(y, f)
                if isinstance(vx, np.ndarray):
                    assert vx.dtype == vy.dtype and np.array_equal(vx, vy), (topic, i, f)
                else:
                    assert type(vx) is type(vy) and (vx == vy or repr(vx) == repr(vy)), (topic, i, f, vx, vy)


@pytest.fixture
def assert_same_records() -> Callable[[Any, Any], None]:
    """:func:`_assert_same_records`: two batch results hold the same records, bit for bit."""
    return _assert_same_records
