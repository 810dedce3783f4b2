"""Benchmark: "equal" answers modelled (ordinal probit tie band) against dropped, and logit against probit.

Synthetic utilities on the unit cube: 2-D ``u(x) = 2 sin(3 x1) - 3 (x2 - 1/2)^2`` and 4-D
``u(x) = 2 sin(3 x1) + 2 x2^2 - 1.5 cos(4 x3) + x4``. ``N`` points, ``M = N`` comparisons between random
pairs; the oracle's noisy difference is ``(u_i + eps_i) - (u_j + eps_j)``, ``eps ~ N(0, 1)`` per side (the
outcome model's ``noise = 1``), and the answer is "equal" when its magnitude is below a band chosen per
utility as the 30 % quantile of ``|difference|`` over 200 000 independent random pairs, so that about 30 % of
the answers are "equal" (the measured share is printed per setting). Every model sees the same strict pairs:

* ``ties modelled``: ``outcome_model.ties = "model"`` with the default band ``tie_band = 0.5`` (not the data's);
* ``+ fitted band``: the same with ``fit_tie_band = true`` (``log delta`` fitted with the kernel);
* ``ties dropped``: ``ties = "drop"`` (today's behaviour: the strict pairs alone);
* ``logit, dropped``: ``likelihood = "logit"``, ties dropped (compare with the probit row above it).

All fit the kernel hyperparameters by evidence maximisation (the outcome model's defaults, one random restart
from the seed's generator). Reported per setting, mean +- standard error over the seeds: the accuracy on 2000
held-out pairs of new points (does the predicted mean order them like the noise-free utility?) and the fit time,
then the paired accuracy differences against "ties dropped (probit)" (same data sets), mean +- standard error.

    python benchmarks/bench_ties.py            # N = 100, 300; d = 2, 4; 6 seeds (a few minutes)
    python benchmarks/bench_ties.py --quick    # N = 100, 3 seeds
    python benchmarks/bench_ties.py --n 200 --seeds 10
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ[_var] = "1"

import argparse  # noqa: E402
import math  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402

from prefgrasp_core.components.reward_models import GPPreferenceConfig, GPPreferenceModel  # noqa: E402

TIE_SHARE = 0.30
N_TEST_PAIRS = 2000

UTILITIES = {
    2: lambda x: 2.0 * np.sin(3.0 * x[:, 0]) - 3.0 * (x[:, 1] - 0.5) ** 2,
    4: lambda x: 2.0 * np.sin(3.0 * x[:, 0]) + 2.0 * x[:, 1] ** 2 - 1.5 * np.cos(4.0 * x[:, 2]) + x[:, 3],
}

VARIANTS = {
    "ties modelled (band 0.5)": {"ties": "model"},
    "ties modelled + fitted band": {"ties": "model", "fit_tie_band": True},
    "ties dropped (probit)": {"ties": "drop"},
    "logit, ties dropped": {"ties": "drop", "likelihood": "logit"},
}


def _random_pairs(rng: np.random.Generator, n: int, m: int) -> np.ndarray:
    pairs = rng.integers(0, n, size=(2 * m, 2))
    return pairs[pairs[:, 0] != pairs[:, 1]][:m]


def _noisy_difference(rng: np.random.Generator, u: np.ndarray, pairs: np.ndarray) -> np.ndarray:
    eps = rng.standard_normal(pairs.shape)
    return (u[pairs[:, 0]] + eps[:, 0]) - (u[pairs[:, 1]] + eps[:, 1])


def calibrated_band(d: int) -> float:
    """The |noisy difference| below which TIE_SHARE of random comparisons fall (independent sample)."""
    rng = np.random.default_rng(12345 + d)
    x = rng.uniform(size=(20000, d))
    u = UTILITIES[d](x)
    diff = _noisy_difference(rng, u, _random_pairs(rng, x.shape[0], 200000))
    return float(np.quantile(np.abs(diff), TIE_SHARE))


def one_seed(d: int, n: int, seed: int, band: float) -> tuple[dict[str, tuple[float, float, float]], float]:
    """{variant: (held-out accuracy, fit seconds, fitted band or NaN)} and the share of "equal" answers."""
    rng = np.random.default_rng([seed, d, n])
    X = rng.uniform(size=(n, d))
    u = UTILITIES[d](X)
    comp = _random_pairs(rng, n, n)
    diff = _noisy_difference(rng, u, comp)
    equal = np.abs(diff) < band
    strict = comp[~equal]
    pairs = np.where(diff[~equal, None] > 0, strict, strict[:, ::-1])
    ties = comp[equal]
    X_test = rng.uniform(size=(2 * N_TEST_PAIRS, d))
    u_test = UTILITIES[d](X_test)
    test = np.arange(2 * N_TEST_PAIRS).reshape(-1, 2)
    truth = u_test[test[:, 0]] > u_test[test[:, 1]]
    out = {}
    for name, settings in VARIANTS.items():
        model = GPPreferenceModel(d, GPPreferenceConfig(**settings))
        t0 = time.perf_counter()
        model.fit(X, pairs, rng=np.random.default_rng(seed), ties=ties)
        seconds = time.perf_counter() - t0
        mean = model.predict(X_test)[0]
        accuracy = float(np.mean((mean[test[:, 0]] > mean[test[:, 1]]) == truth))
        fitted = model.model.tie_band_ if settings.get("fit_tie_band") else None
        out[name] = (accuracy, seconds, math.nan if fitted is None else float(fitted))
    return out, float(np.mean(equal))


def _mean_se(values: list[float]) -> tuple[float, float]:
    a = np.asarray(values, dtype=float)
    return float(a.mean()), float(a.std(ddof=1) / math.sqrt(a.size)) if a.size > 1 else 0.0


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--n", default="100,300", help="comma-separated numbers of points (M = N comparisons)")
    parser.add_argument("--dims", default="2,4", help="comma-separated utility dimensions (2 and/or 4)")
    parser.add_argument("--seeds", type=int, default=6)
    parser.add_argument("--quick", action="store_true", help="N = 100, 3 seeds")
    args = parser.parse_args()
    sizes = [100] if args.quick else [int(v) for v in args.n.split(",")]
    seeds = 3 if args.quick else args.seeds
    dims = [int(v) for v in args.dims.split(",")]
    print(f"{seeds} seeds; M = N random comparisons; oracle noise 1 per side; {N_TEST_PAIRS} held-out pairs")
    for d in dims:
        band = calibrated_band(d)
        for n in sizes:
            results: dict[str, list[tuple[float, float, float]]] = {name: [] for name in VARIANTS}
            shares = []
            for seed in range(seeds):
                res, share = one_seed(d, n, seed, band)
                shares.append(share)
                for name, value in res.items():
                    results[name].append(value)
            print(
                f"\nd = {d}, N = {n}: oracle band {band:.3f} -> 'equal' share {np.mean(shares):.1%} "
                f"(min {min(shares):.1%}, max {max(shares):.1%})"
            )
            print(f"  {'variant':30s} {'held-out accuracy':>20s} {'fit time [s]':>16s}")
            for name, values in results.items():
                acc, acc_se = _mean_se([v[0] for v in values])
                sec, sec_se = _mean_se([v[1] for v in values])
                bands = [v[2] for v in values if not math.isnan(v[2])]
                note = f"   fitted band {np.mean(bands):.3f} +- {_mean_se(bands)[1]:.3f}" if bands else ""
                print(f"  {name:30s} {acc:9.4f} +- {acc_se:.4f} {sec:9.3f} +- {sec_se:.3f}{note}")
            base = [v[0] for v in results["ties dropped (probit)"]]
            for name in ("ties modelled (band 0.5)", "ties modelled + fitted band", "logit, ties dropped"):
                delta, delta_se = _mean_se([v[0] - b for v, b in zip(results[name], base, strict=True)])
                print(f"  paired accuracy difference, {name} - ties dropped (probit): {delta:+.4f} +- {delta_se:.4f}")


if __name__ == "__main__":
    main()
