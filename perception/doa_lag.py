"""The lag search of ``perception.doa``: the band-limited GCC as a function of the delay.

The weighted cross-spectrum of a frame pair (or the tracker's accumulated one) is turned into
its correlation on a quarter-sample grid of lags within +-max_tau by two real matrix
products, and its highest peak refined by Newton steps on the exact band-limited function (no
parabola bias). One ``LagSearch`` per FFT size and band is built and shared (``lag_search``).
"""

from __future__ import annotations

import math

import numpy as np


def gcc_lags_s(fs: float, max_tau_s: float, step_samples: float = 0.25) -> np.ndarray:
    """The lag grid of ``gcc_phat``'s correlation: +-max_tau_s in about quarter samples."""
    half = max(1, int(math.ceil(max_tau_s * fs / step_samples)))
    return np.linspace(-max_tau_s, max_tau_s, 2 * half + 1)


class LagSearch:
    """The band-limited GCC as a function of the lag for one FFT size and band: evaluated on
    a grid of lags within +-max_tau and refined by Newton steps."""

    def __init__(self, nfft: int, fs: float, max_tau: float, band_hz: tuple[float, float],
                 step_samples: float = 0.25) -> None:
        freqs = np.fft.rfftfreq(nfft, 1.0 / fs)
        self.bins = np.flatnonzero((freqs >= band_hz[0]) & (freqs <= band_hz[1]))
        if self.bins.size == 0:
            raise ValueError(f"no FFT bin in {band_hz} Hz at nfft {nfft}, fs {fs}")
        self.band = slice(int(self.bins[0]), int(self.bins[-1]) + 1)  # the bins, a run
        self.omega = 2.0 * np.pi * freqs[self.bins]
        self.omega2 = self.omega ** 2
        self._rotate = -1j * self.omega  # e^{-j w tau} = exp(this * tau)
        self.max_tau = max_tau
        self.lags_s = gcc_lags_s(fs, max_tau, step_samples)
        self.grid_step = float(self.lags_s[1] - self.lags_s[0])
        # Re(G e^{-j w tau}) = Re(G) cos(w tau) + Im(G) sin(w tau): two real products, which
        # are faster than one complex one and keep BLAS from waking threads for tiny sizes
        phase = np.outer(self.omega, self.lags_s)
        self._cos = np.ascontiguousarray(np.cos(phase))
        self._sin = np.ascontiguousarray(np.sin(phase))

    def correlation(self, cross: np.ndarray) -> np.ndarray:
        """GCC on the lag grid of weighted cross-spectra restricted to ``bins`` (the last
        axis; one row per frame for 2-D input)."""
        return cross.real @ self._cos + cross.imag @ self._sin

    def peak(self, cross: np.ndarray) -> tuple[float, float, np.ndarray]:
        """(tau of the highest peak, its GCC value, the GCC on the grid)."""
        corr = self.correlation(cross)
        i = int(corr.argmax())
        tau = float(self.lags_s[i])
        lo, hi = float(self.lags_s[max(0, i - 1)]), float(self.lags_s[min(corr.size - 1, i + 1)])
        value = float(corr[i])
        total = np.add.reduce  # a sum without ndarray.sum's Python layers: a block's many
        for _ in range(3):  # Newton on r'(tau) = 0, kept inside the grid cell
            rot = cross * np.exp(self._rotate * tau)
            value = float(total(rot.real))
            d1 = float(total(self.omega * rot.imag))  # d/dtau of Re(sum rot)
            d2 = -float(total(self.omega2 * rot.real))
            if d2 >= 0:
                break
            step = -d1 / d2
            tau = min(hi, max(lo, tau + step))
            if abs(step) < 1e-3 * self.grid_step:
                break
        else:
            value = float(total((cross * np.exp(self._rotate * tau)).real))
        return min(self.max_tau, max(-self.max_tau, tau)), value, corr


_SEARCH_CACHE: dict[tuple, LagSearch] = {}


def lag_search(nfft: int, fs: float, max_tau: float, band_hz: tuple[float, float]) -> LagSearch:
    """The ``LagSearch`` of these settings, shared: its tables are built once."""
    key = (nfft, float(fs), float(max_tau), tuple(band_hz))
    found = _SEARCH_CACHE.get(key)
    if found is None:
        if len(_SEARCH_CACHE) > 32:
            _SEARCH_CACHE.clear()
        found = _SEARCH_CACHE[key] = LagSearch(nfft, fs, max_tau, band_hz)
    return found
