"""Helpers of the compiled-loop tests: records compared field for field, bit for bit."""
from __future__ import annotations

from typing import Any

import numpy as np

from feed_axis_sim.sim.schedule import TOPICS


def assert_same_records(a: Any, b: Any) -> None:
    """The records of two batch results (``.records``) are equal in every topic, type, stamp and
    field: arrays of the same dtype and bits, scalars and tuples of the same type and value."""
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
                    assert type(vx) is type(vy) and vx == vy, (topic, i, f, vx, vy)
