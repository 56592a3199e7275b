"""One LMS identification pass (K = 25,000 samples, Q = 1,000 taps): dfid against padasip
and the best pure-numpy loop, in ns per sample·tap, with ratios measured in one run.

    python benches/python/lms_compare.py            # full size, median of 5 repeats
    python benches/python/lms_compare.py --quick    # small, once: keeps the script alive in CI
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

from dfid import _core


def numpy_loop(x: np.ndarray, d: np.ndarray, q: int, mu: float) -> np.ndarray:
    """Plain LMS with a precomputed window view: one dot and one axpy per sample."""
    padded = np.concatenate([np.zeros(q - 1), x])
    windows = np.lib.stride_tricks.sliding_window_view(padded, q)[:, ::-1]
    w = np.zeros(q)
    step = 2.0 * mu
    for k in range(len(x)):
        xk = windows[k]
        e = d[k] - w @ xk
        w += (step * e) * xk
    return w


def padasip_pass(x: np.ndarray, d: np.ndarray, q: int, mu: float) -> np.ndarray:
    import padasip

    padded = np.concatenate([np.zeros(q - 1), x])
    windows = np.lib.stride_tricks.sliding_window_view(padded, q)[:, ::-1]
    f = padasip.filters.FilterLMS(q, mu=2.0 * mu, w="zeros")
    # adapt() per sample: run() would first copy all K windows and keep a K x Q weight history.
    for k in range(len(x)):
        f.adapt(d[k], windows[k])
    return f.w


def dfid_pass(x: np.ndarray, d: np.ndarray, q: int, mu: float) -> np.ndarray:
    w, _, _ = _core.lms_identify(x[:, None], d[:, None], q, mu, False, 0.0, 0.0, 1, False)
    return w[0, 0]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true")
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    k, q, repeats = (2_000, 100, 1) if args.quick else (25_000, 1_000, args.repeats)
    rng = np.random.default_rng(0)
    x = rng.standard_normal(k)
    h = rng.standard_normal(q) * np.exp(-np.arange(q) / (q / 5))
    d = np.convolve(x, h)[:k]
    mu = 0.5 / (q * np.mean(x**2))

    runners = {"dfid (Rust)": dfid_pass, "numpy loop": numpy_loop}
    try:
        import padasip  # noqa: F401

        runners["padasip FilterLMS"] = padasip_pass
    except ImportError:
        print("padasip not installed: pip install 'dfid[bench]'")
    results = {}
    weights = {}
    for name, f in runners.items():
        times = []
        for _ in range(repeats):
            t0 = time.perf_counter()
            weights[name] = f(x, d, q, mu)
            times.append(time.perf_counter() - t0)
        results[name] = statistics.median(times)
    ref = weights["dfid (Rust)"]
    base = results["dfid (Rust)"]
    print(f"LMS identification, one pass, K = {k}, Q = {q} (median of {repeats})")
    head = ("implementation", "ms", "ns/sample·tap", "× dfid time", "max |Δw|")
    print(f"{head[0]:<20} {head[1]:>10} {head[2]:>15} {head[3]:>12} {head[4]:>10}")
    for name, t in results.items():
        dw = np.abs(weights[name] - ref).max()
        print(
            f"{name:<20} {t * 1e3:>10.2f} {t / (k * q) * 1e9:>15.3f} {t / base:>12.1f} {dw:>10.1e}"
        )


if __name__ == "__main__":
    main()
