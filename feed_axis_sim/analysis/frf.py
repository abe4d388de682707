"""Frequency response estimation: the H1 estimator with Welch averaging, and its coherence.

``h1_estimate`` is a pure function over two sampled signals (scipy's Welch/CSD underneath);
:class:`WelchH1` computes the same estimate from a stream of blocks with bounded memory (one
segment of each signal is kept), which is what :mod:`feed_axis_sim.analysis.analyzer` uses
to estimate an FRF from a recording of any length.

H1 = S_uy / S_uu (noise on the output is averaged out; noise on the input biases |H| low),
coherence = |S_uy|^2 / (S_uu S_yy), both from the same Hann-windowed, 50 % overlapping
segments. The spectral scaling (density, one-sided) cancels in both ratios.
"""
from __future__ import annotations

from typing import Literal

import numpy as np
from scipy import signal

__all__ = ["h1_estimate", "WelchH1"]

Detrend = Literal["constant", "linear", False]


def h1_estimate(u: np.ndarray, y: np.ndarray, fs: float, nperseg: int, *,
                detrend: Detrend = "constant", noverlap: int | None = None
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """H1 estimate of the FRF from input ``u`` to output ``y``, Welch-averaged.

    Parameters
    ----------
    u, y : (n,) arrays
        Input and output, sampled together at ``fs`` (e.g. setpoint position [m] and load
        position [m]: H is then dimensionless).
    fs : float
        Sampling rate [Hz].
    nperseg : int
        Segment length [samples]; the frequency resolution is ``fs / nperseg`` [Hz].
    detrend : {"constant", "linear", False}
        Per-segment detrending ("linear" suits position signals that ramp).
    noverlap : int, optional
        Overlap [samples], default ``nperseg // 2``.

    Returns
    -------
    f : (nperseg // 2 + 1,) array
        Frequencies [Hz].
    H : complex array
        H1 = S_uy / S_uu [unit of y / unit of u].
    coherence : array
        Magnitude-squared coherence in [0, 1].
    """
    u = np.asarray(u, dtype=float)
    y = np.asarray(y, dtype=float)
    if u.shape != y.shape or u.ndim != 1:
        raise ValueError(f"u and y must be 1-D of equal length, got {u.shape} and {y.shape}")
    if nperseg < 2 or nperseg > u.size:
        raise ValueError(f"nperseg={nperseg} needs 2 <= nperseg <= len(u) = {u.size}")
    kw = dict(fs=fs, window="hann", nperseg=nperseg, noverlap=noverlap, detrend=detrend)
    f, s_uy = signal.csd(u, y, **kw)          # scipy: conj(U) Y, i.e. S_uy
    _, s_uu = signal.welch(u, **kw)
    _, s_yy = signal.welch(y, **kw)
    with np.errstate(divide="ignore", invalid="ignore"):
        H = s_uy / s_uu
        coh = np.abs(s_uy) ** 2 / (s_uu * s_yy)
    return f, H, np.real(coh)


class WelchH1:
    """Streaming H1 / coherence: the same segments as :func:`h1_estimate`, fed in blocks.

    Parameters
    ----------
    fs : float
        Sampling rate [Hz].
    nperseg : int
        Segment length [samples].
    detrend : {"constant", "linear", False}
        Per-segment detrending, as in :func:`h1_estimate`.
    noverlap : int, optional
        Overlap [samples], default ``nperseg // 2``.
    """

    def __init__(self, fs: float, nperseg: int, *, detrend: Detrend = "constant",
                 noverlap: int | None = None) -> None:
        if nperseg < 2:
            raise ValueError("nperseg must be at least 2")
        self.fs, self.nperseg, self.detrend = float(fs), int(nperseg), detrend
        self.noverlap = nperseg // 2 if noverlap is None else int(noverlap)
        self.step = self.nperseg - self.noverlap
        self.window = signal.get_window("hann", self.nperseg)
        self._u = np.zeros(0)
        self._y = np.zeros(0)
        nf = self.nperseg // 2 + 1
        self.s_uy = np.zeros(nf, dtype=complex)
        self.s_uu = np.zeros(nf)
        self.s_yy = np.zeros(nf)
        self.segments = 0

    def _spectrum(self, x: np.ndarray) -> np.ndarray:
        if self.detrend:
            x = signal.detrend(x, type=self.detrend)
        return np.fft.rfft(x * self.window)

    def feed(self, u: np.ndarray, y: np.ndarray) -> None:
        """Append samples (equal lengths) and average every segment that became complete."""
        self._u = np.concatenate([self._u, np.asarray(u, dtype=float)])
        self._y = np.concatenate([self._y, np.asarray(y, dtype=float)])
        start = 0
        while start + self.nperseg <= self._u.size:
            U = self._spectrum(self._u[start:start + self.nperseg])
            Y = self._spectrum(self._y[start:start + self.nperseg])
            self.s_uy += np.conj(U) * Y
            self.s_uu += np.abs(U) ** 2
            self.s_yy += np.abs(Y) ** 2
            self.segments += 1
            start += self.step
        # keep only what a later segment still needs (bounded memory)
        self._u = self._u[start:]
        self._y = self._y[start:]

    def result(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(f [Hz], H1, coherence); NaN where no segment was complete."""
        f = np.fft.rfftfreq(self.nperseg, 1.0 / self.fs)
        with np.errstate(divide="ignore", invalid="ignore"):
            H = self.s_uy / self.s_uu
            coh = np.abs(self.s_uy) ** 2 / (self.s_uu * self.s_yy)
        return f, H, np.real(coh)
