"""Table 1 of seed paper 000 (the kv sweep's published results) and the cost C(kv) of eq. (22)."""
from __future__ import annotations

from typing import Sequence

import numpy as np

from feed_axis_sim.typing import FloatArray

__all__ = ["TABLE1", "TABLE1_KV_PER_MIN", "Column", "cost_function"]

#: Table 1 of the paper: kv [1/min], error [µm], τ [s], energy [kJ/cycle], C [-] (as printed)
TABLE1: tuple[tuple[float, float, float, float, float], ...] = (
    (625, 758, 1.548, 2.948, -0.852),
    (925, 479, 1.434, 3.508, -1.127),
    (1225, 337, 1.386, 3.850, -1.272),
    (1525, 246, 1.363, 4.068, -1.366),
    (1825, 173, 1.351, 4.211, -1.448),
    (2125, 102, 1.343, 4.309, -1.531),
    (2425, 41, 1.338, 4.378, -1.604),
    (2500, 28, 1.334, 4.427, -1.620),
    (2725, 5, 1.334, 4.427, -1.648),
    (3025, 36, 1.331, 4.462, -1.603),
    (3325, 55, 1.329, 4.488, -1.577),
    (3625, 64, 1.327, 4.507, -1.563),
    (3925, 65, 1.325, 4.521, -1.561),
    (4225, 59, 1.324, 4.531, -1.569),
    (4525, 51, 1.323, 4.540, -1.579),
    (4825, 44, 1.322, 4.545, -1.588),
    (5125, 38, 1.321, 4.550, -1.595),
    (5425, 33, 1.320, 4.553, -1.602),
    (5725, 29, 1.319, 4.556, -1.608),
    (6025, 25, 1.319, 4.558, -1.613),
)
TABLE1_KV_PER_MIN: tuple[float, ...] = tuple(r[0] for r in TABLE1)

#: a column of a results table: a sequence or an array of floats
Column = Sequence[float] | np.ndarray


# --- eq. (22) --------------------------------------------------------------------------------

def cost_function(err: Column, ener: Column, tau: Column) -> FloatArray:
    """Cost C(kv) of eq. (22) over one table of results.

    C = err / err_max - ener_min / ener - τ_min / τ, with the extremes taken over the
    table's own columns (so C lies in [-2, 1]).

    Parameters
    ----------
    err : sequence of float
        Static position error per kv (any unit, > 0 somewhere).
    ener : sequence of float
        Energy per cycle per kv (any unit, > 0).
    tau : sequence of float
        Response time per kv [s] (> 0).

    Returns
    -------
    ndarray
        C per row [-].
    """
    e, E, t = (np.asarray(v, dtype=float) for v in (err, ener, tau))
    c: FloatArray = e / e.max() - E.min() / E - t.min() / t
    return c
