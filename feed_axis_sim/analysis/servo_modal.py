"""Modal analysis and identification of the ball-screw servo axis (seed paper 000, Sections 4, 5, 7).

* :func:`modal_analysis`: undamped natural frequencies and mode shapes of eq. (20), and the
  modal deformations of the five springs of Fig. 9.
* :func:`identify_support_stiffness`: the support stiffness k_S^A (found by FEM in the paper,
  unknown here) such that the first natural frequency with the nut at mid-stroke is the
  paper's 152 Hz (Section 5).
* :func:`stiffness_sensitivity`: f1 as each stiffness goes from 0.5 to 1.5 x nominal (Fig. 10).
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any, Iterable

import numpy as np
import scipy.optimize

from feed_axis_sim.models.ballscrew_axis import (SPRING_NAMES, BallScrewAxis, BallScrewAxisParams,
                                                 spring_deformation_matrix)
from feed_axis_sim.typing import FloatArray

__all__ = ["LUMPED_SPRINGS", "ModalResult", "modal_analysis", "identify_support_stiffness", "stiffness_sensitivity",
           "F1_PAPER_HZ", "STIFFNESS_PARAMETERS"]

#: the five lumped springs of eqs. (3), (5), (9), (12), (14) (Fig. 9 order)
LUMPED_SPRINGS = ("k12T", "k23T", "k0A", "k12A", "k23A")

#: first natural frequency with the nut at mid-stroke, paper Section 5 and Fig. 7
F1_PAPER_HZ = 152.0

#: the stiffness parameters of the chain, by their place in the parameter file
STIFFNESS_PARAMETERS = ("screw.k_S_A", "screw.k_B_A", "screw.k_12_A", "screw.k_23_A",
                        "driveline.k_EJ_T", "motor.k_M_T", "screw.E", "screw.G")


@dataclass(frozen=True)
class ModalResult:
    """Natural frequencies and mode shapes at one nut position (:func:`modal_analysis`)."""

    x2: float                                # nut position [m]
    frequencies_hz: tuple[float, ...]        # rigid-body mode excluded
    mode_shapes: FloatArray                  # (6, 5) mass-normalised, columns as frequencies_hz
    modal_deformation: dict[str, float]      # first mode, normalised to the largest = 1

    @property
    def first_hz(self) -> float:
        """The first natural frequency [Hz]."""
        return self.frequencies_hz[0]


def modal_analysis(params: BallScrewAxisParams, x2: float | None = None) -> ModalResult:
    """Eq. (20) at nut position ``x2`` (default mid-stroke)."""
    plant = BallScrewAxis(params)
    x2 = plant.x2_mid if x2 is None else x2
    f, phi = plant.natural_frequencies(x2)
    D = spring_deformation_matrix(params.h)
    # a rotation and a translation are compared through their spring forces' work: the
    # deformation of a torsional spring is expressed at the slide as h * Δθ (the paper's Fig. 9
    # compares all five on one axis)
    scale = np.array([params.h, params.h, 1.0, 1.0, 1.0])
    delta = np.abs(D @ phi[:, 1]) * scale
    delta = delta / delta.max()
    return ModalResult(x2=x2, frequencies_hz=tuple(float(v) for v in f[1:]), mode_shapes=phi[:, 1:],
                       modal_deformation={n: float(d) for n, d in zip(SPRING_NAMES, delta)})


def _with(params: BallScrewAxisParams, name: str, value: float) -> BallScrewAxisParams:
    group, field = name.split(".")
    sub = dataclasses.replace(getattr(params, group), **{field: value})
    return dataclasses.replace(params, **{group: sub})


def first_frequency(params: BallScrewAxisParams, x2: float | None = None) -> float:
    """The first natural frequency [Hz] with the nut at ``x2`` [m] (default mid-stroke)."""
    plant = BallScrewAxis(params)
    return plant.first_natural_frequency_rad(plant.x2_mid if x2 is None else x2) / (2 * math.pi)


def identify_support_stiffness(params: BallScrewAxisParams, f_target_hz: float = F1_PAPER_HZ
                               ) -> tuple[float, float]:
    """k_S^A [N/m] giving f1 = f_target at mid-stroke, and the f1 reached [Hz].

    f1 rises monotonically with k_S^A (a stiffer spring in series), so a bracketed root in
    log k_S^A is unique.
    """
    def resid(log_k: float) -> float:
        return first_frequency(_with(params, "screw.k_S_A", math.exp(log_k))) - f_target_hz

    lo, hi = math.log(1e6), math.log(1e13)
    if resid(hi) < 0:
        raise ValueError(f"f1 = {f_target_hz} Hz is out of reach even with a rigid support: "
                         "the rest of the chain is too soft or the slide too heavy")
    k = math.exp(scipy.optimize.brentq(resid, lo, hi, xtol=1e-12))
    return k, first_frequency(_with(params, "screw.k_S_A", k))


def stiffness_sensitivity(params: BallScrewAxisParams, scales: Iterable[float] = np.linspace(0.5, 1.5, 11),
                          names: tuple[str, ...] = STIFFNESS_PARAMETERS) -> list[dict[str, Any]]:
    """Rows {parameter, scale, first_hz}: each stiffness scaled alone (Fig. 10 for k_S^A).

    Parameters
    ----------
    params : BallScrewAxisParams
    scales : iterable of float
        Factors on the nominal value [-].
    names : tuple of str
        Dotted parameter names (:data:`STIFFNESS_PARAMETERS`).

    Returns
    -------
    list of dict
        ``parameter`` (str), ``scale`` [-], ``first_hz`` [Hz], parameter by parameter.
    """
    rows: list[dict[str, Any]] = []
    for name in names:
        group, field = name.split(".")
        nominal = getattr(getattr(params, group), field)
        for s in scales:
            rows.append({"parameter": name, "scale": float(s),
                         "first_hz": first_frequency(_with(params, name, nominal * float(s)))})
    return rows
