"""Whether a drive came back whole on a loopback: an input wired to an output records the
drive itself, so a stream that dropped or repeated frames shows as a lag that moves along
the record, and a stretch the card left silent as one the loopback no longer explains.

PulseAudio on a busy machine does both without flagging an over- or underrun: with the
test suite's server, 2 to 6 in 60 one-second acquisitions beside eight busy processes had
12 or so frames missing mid-record, and neither PortAudio nor ALSA said so.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from .._lazy import lazy

if TYPE_CHECKING:
    import scipy.linalg
    import scipy.signal
else:
    scipy = lazy("scipy")

__all__ = ["breaks"]

#: Seconds per block checked.
BLOCK = 0.01
#: Taps of the loopback's impulse response fitted around its latency (its converters'
#: filters and any fractional delay).
TAPS = 64
#: The most of a block's recorded energy the fitted loopback may leave unexplained: a
#: dropped or repeated frame, or silence, leaves all of it (0 dB); a cable at 20 dB SNR 1 %.
LEFT = 0.01
#: Blocks of the drive quieter than this share of its RMS are not checked.
QUIET = 0.01
#: A second peak of the loopback's correlation with the drive this close to the first makes
#: the latency ambiguous (a steady tone): such a drive is not checked.
AMBIGUOUS = 0.9


def breaks(played: np.ndarray, recorded: np.ndarray, fs: float) -> list[str]:
    """Where the loopback ``recorded`` stops following ``played``: the blocks that the
    loopback's impulse response, fitted by least squares to the whole record, does not
    explain (frames dropped or repeated shift what follows; a silent stretch is missing).

    Parameters
    ----------
    played : ndarray, shape (samples,)
        The drive sent to the looped output.
    recorded : ndarray, shape (samples,)
        The looped input, recorded from the drive's first frame on (the latency in it).
    fs : float
        Hz.

    Returns
    -------
    list of str
        One line saying where it broke; empty when it came back whole, or when the drive
        repeats within the record so that its latency cannot be told (a steady tone).
    """
    played = np.asarray(played, float)
    recorded = np.asarray(recorded, float)
    n = played.shape[0]
    if n < 2 * TAPS or not np.any(played):
        return []
    if not np.any(recorded):
        return ["the loopback input stayed silent"]
    cross = scipy.signal.correlate(recorded, played, mode="full", method="fft")[n - 1 :]
    peak = int(np.argmax(np.abs(cross)))  # recorded[t] ~ played[t - peak]
    others = np.abs(cross).copy()
    others[max(0, peak - TAPS) : peak + TAPS] = 0.0
    if others.max() > AMBIGUOUS * abs(cross[peak]):
        return []  # a drive that repeats (a steady tone): its latency cannot be told
    first = max(0, peak - TAPS // 2)
    taps = min(TAPS, n - first)
    heard = played[: n - first]  # what reached the record: the rest plays past its end
    m = heard.shape[0]
    auto = scipy.signal.correlate(heard, heard, mode="full", method="fft")[m - 1 : m - 1 + taps]
    auto[0] *= 1 + 1e-9
    h = scipy.linalg.solve_toeplitz(auto, cross[first : first + taps])
    predicted = np.zeros(n)
    predicted[first:] = scipy.signal.oaconvolve(played, h)[: n - first]
    left = recorded - predicted
    block = max(TAPS, round(BLOCK * fs))
    rms = float(np.sqrt(np.mean(played**2)))
    checked, broken = 0, []
    for start in range(first + taps, n - taps - block + 1, block):  # full histories only
        rows = slice(start, start + block)
        source = played[max(0, start - first - taps) : start - first + block]
        if np.sqrt(np.mean(source**2)) < QUIET * rms:
            continue
        checked += 1
        energy = float(np.dot(recorded[rows], recorded[rows]))
        if float(np.dot(left[rows], left[rows])) > LEFT * max(energy, 1e-300):
            broken.append(start)
    if not broken:
        return []
    return [
        f"the loopback did not follow the drive in {len(broken)} of {checked} blocks of "
        f"{block / fs * 1e3:.0f} ms, the first at {broken[0] / fs:.3f} s (frames dropped, "
        "repeated or silent)"
    ]
