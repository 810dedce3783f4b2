"""Benchmark: prefgrasp's GPPreference against BoTorch's PairwiseGP on the same synthetic data.

Utility ``R(o) = -o1 - o2^2 / 8 + 5`` of a 2-D outcome ``o1 in [0, 10]``, ``o2 in [0, 8]``; both
models see the outcomes scaled to the unit square. ``N`` points and ``M = N`` noisy comparisons
(the winner has the larger ``R + eps``, ``eps ~ N(0, 1)`` drawn for each side), either between
random pairs of points or between consecutive points ``(i, i + 1)`` (cyclic). Both models fit
their hyperparameters by maximising their Laplace evidence: ``GPPreference.fit`` (defaults, one
deterministic start) and ``fit_gpytorch_mll`` on ``PairwiseLaplaceMarginalLogLikelihood``
(BoTorch's default, which adds its hyperparameter priors). Because priors matter for small ``N``,
GPPreference is also run MAP-II with two lengthscale priors: "+weak" is our optional weak prior
(``WEAK_LENGTHSCALE_PRIOR``, Gamma(2, 0.5) on the standardised lengthscales, the outcome model's
``lengthscale_prior = [2.0, 0.5]``), "+PGP" BoTorch's own (Gamma(2.4, 2.7) on the unit-square
lengthscales, its outputscale box). Reported per ``N`` (median over the
seeds): fit time, time to predict mean and variance at 2000 held-out points (PairwiseGP is asked
for one joint posterior over all of them), accuracy on 2000 held-out pairs (the ordering of the
noise-free utility) and Kendall's tau between the predicted mean and the utility. Also reports
the cost of one active-learning decision (Eq. 3.7, ``expected_information_gain``) at N = 500.

Threads are pinned to one (environment variables set before numpy/torch are imported, plus
threadpoolctl and ``torch.set_num_threads`` when available), so that the timings compare
algorithms, not BLAS thread counts.

    python benchmarks/bench_preference_gp.py            # N up to 2000, 5 seeds (25-35 minutes)
    python benchmarks/bench_preference_gp.py --quick    # N <= 200, 2 seeds (under a minute)
    python benchmarks/bench_preference_gp.py --n 200,800 --seeds 3 --cap 30

The reference needs ``pip install torch==2.13.0 botorch==0.18.1``; without it only our side runs.
"""

from __future__ import annotations

import os

_THREAD_VARS = (
    "OMP_NUM_THREADS",
    "OPENBLAS_NUM_THREADS",
    "MKL_NUM_THREADS",
    "VECLIB_MAXIMUM_THREADS",
    "NUMEXPR_NUM_THREADS",
)
for _var in _THREAD_VARS:
    os.environ[_var] = "1"

import argparse  # noqa: E402
import math  # noqa: E402
import platform  # noqa: E402
import statistics  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
import warnings  # noqa: E402

import numpy as np  # noqa: E402
from scipy.stats import kendalltau  # noqa: E402

from prefgrasp_core.active import expected_information_gain  # noqa: E402
from prefgrasp_core.components.reward_models import GPPreferenceConfig  # noqa: E402
from prefgrasp_core.gp.kernels import SquaredExponential  # noqa: E402
from prefgrasp_core.gp.preference import WEAK_LENGTHSCALE_PRIOR, GPPreference  # noqa: E402

try:
    from threadpoolctl import threadpool_limits

    _THREADPOOL = threadpool_limits(limits=1)
except ImportError:  # pragma: no cover - optional
    _THREADPOOL = None

try:
    import torch
    from botorch import __version__ as _BOTORCH_VERSION
    from botorch.fit import fit_gpytorch_mll
    from botorch.models.pairwise_gp import PairwiseGP, PairwiseLaplaceMarginalLogLikelihood

    torch.set_num_threads(1)
    _HAVE_BOTORCH = True
except ImportError:
    _HAVE_BOTORCH = False

FULL_N = (25, 100, 200, 400, 800, 1600, 2000)
QUICK_N = (25, 100, 200)
N_TEST = 2000
SCHEMES = ("random", "consecutive")
OUTCOME_RANGE = np.array([10.0, 8.0])


# ---- data -----------------------------------------------------------------------------------
def utility(o: np.ndarray) -> np.ndarray:
    """``R(o) = -o1 - o2^2 / 8 + 5`` for outcomes ``o`` (q, 2) in natural units."""
    return -o[:, 0] - o[:, 1] ** 2 / 8.0 + 5.0


def outcomes(rng: np.random.Generator, q: int) -> np.ndarray:
    return rng.uniform(0.0, 1.0, size=(q, 2)) * OUTCOME_RANGE


def comparisons(rng: np.random.Generator, o: np.ndarray, scheme: str) -> np.ndarray:
    """``M = N`` noisy comparisons ``[winner, loser]`` (M, 2)."""
    n = o.shape[0]
    if scheme == "random":
        i = rng.integers(0, n, size=n)
        j = (i + rng.integers(1, n, size=n)) % n  # uniform over the other points
    else:
        i = np.arange(n)
        j = (i + 1) % n
    r = utility(o)
    first = r[i] + rng.standard_normal(n) > r[j] + rng.standard_normal(n)
    return np.where(first[:, None], np.column_stack([i, j]), np.column_stack([j, i])).astype(np.int64)


def make_problem(n: int, seed: int, scheme: str):
    rng = np.random.default_rng([seed, n, SCHEMES.index(scheme)])
    o = outcomes(rng, n)
    pairs = comparisons(rng, o, scheme)
    test_rng = np.random.default_rng([seed, 10_000 + n])
    o_test = outcomes(test_rng, N_TEST)
    ia = test_rng.integers(0, N_TEST, size=N_TEST)
    ib = (ia + test_rng.integers(1, N_TEST, size=N_TEST)) % N_TEST
    return o / OUTCOME_RANGE, pairs, o_test / OUTCOME_RANGE, utility(o_test), ia, ib


def scores(mean: np.ndarray, truth: np.ndarray, ia: np.ndarray, ib: np.ndarray) -> tuple[float, float]:
    accuracy = float(np.mean(np.sign(mean[ia] - mean[ib]) == np.sign(truth[ia] - truth[ib])))
    return accuracy, float(kendalltau(mean, truth).statistic)


# ---- the two models ---------------------------------------------------------------------------
def default_model(**settings) -> GPPreference:
    """GPPreference with the outcome model's default settings (``GPPreferenceConfig``): ARD SE kernel on
    standardised inputs, ``sigma_n = 1`` fixed, the thesis's plain evidence; ``fit`` gets no ``rng``, so
    only the deterministic start runs."""
    config = GPPreferenceConfig()
    base = {
        "kernel": None,
        "noise": config.noise,
        "fit_noise": config.fit_noise,
        "n_restarts": config.n_restarts,
        "standardize_x": True,
        "hyperprior": None,
        "likelihood": config.likelihood,
        "tie_band": config.tie_band,
        "fit_tie_band": config.fit_tie_band,
    }
    return GPPreference(**{**base, **settings})


def with_pairwise_gp_prior() -> GPPreference:
    """GPPreference with PairwiseGP's default prior: Gamma(2.4, 2.7) on each lengthscale of the
    unit-square inputs (so no standardisation), started at that prior's mode, and the signal
    variance in PairwiseGP's outputscale box (our variance is twice its outputscale, because its
    likelihood is ``Phi(f_a - f_b)`` where ours is ``Phi((f_a - f_b) / (sqrt 2 sigma_n))``)."""
    kernel = SquaredExponential(
        lengthscale=[1.4 / 2.7] * 2, variance=2.0, variance_bounds=(1e-2, 4e2), lengthscale_bounds=(1e-4, 1e2)
    )
    return default_model(kernel=kernel, standardize_x=False, hyperprior={"lengthscale": (2.4, 2.7)})


def with_weak_prior() -> GPPreference:
    """GPPreference (standardised inputs) maximising evidence + the weak lengthscale prior (MAP-II)."""
    return default_model(hyperprior={"lengthscale": WEAK_LENGTHSCALE_PRIOR})


OURS = (("ours", default_model), ("weak", with_weak_prior), ("prior", with_pairwise_gp_prior))


def run_ours(X, pairs, X_test, make=default_model):
    t0 = time.perf_counter()
    model = make().fit(X, pairs)
    t1 = time.perf_counter()
    mean, _ = model.predict(X_test)
    t2 = time.perf_counter()
    return t1 - t0, t2 - t1, mean


def run_botorch(X, pairs, X_test):
    train_X = torch.as_tensor(X, dtype=torch.float64)
    train_comp = torch.as_tensor(pairs, dtype=torch.long)
    test_X = torch.as_tensor(X_test, dtype=torch.float64)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        t0 = time.perf_counter()
        model = PairwiseGP(train_X, train_comp)
        mll = PairwiseLaplaceMarginalLogLikelihood(model.likelihood, model)
        fit_gpytorch_mll(mll)
        t1 = time.perf_counter()
        with torch.no_grad():
            posterior = model.posterior(test_X)  # one joint posterior over all test points
            mean = posterior.mean.squeeze(-1).numpy()
            posterior.variance  # noqa: B018 - timed like our predictive variance
        t2 = time.perf_counter()
    return t1 - t0, t2 - t1, mean


# ---- active-learning criterion ------------------------------------------------------------------
def eig_cost(n: int = 500, n_candidates: int = 50, seed: int = 0) -> tuple[float, float, float]:
    """Fit at ``n`` points / ``n`` random comparisons, then time Eq. 3.7 for random candidate pairs.

    Returns (ms per decision, fit seconds, mean EIG in nats)."""
    X, pairs, *_ = make_problem(n, seed, "random")
    model = default_model().fit(X, pairs)
    t0 = time.perf_counter()
    model = default_model().fit(X, pairs)
    fit_s = time.perf_counter() - t0
    rng = np.random.default_rng(seed)
    candidates = [(int(a), int(b)) for a, b in rng.integers(0, n, size=(2 * n_candidates, 2)) if a != b][:n_candidates]
    K, state, noise = model.K_train_, model.state_, model.noise_
    expected_information_gain(K, pairs, noise, candidates[0], state=state)  # warm-up
    t0 = time.perf_counter()
    values = [expected_information_gain(K, pairs, noise, c, state=state).value for c in candidates]
    per_decision = (time.perf_counter() - t0) / len(candidates)
    return 1e3 * per_decision, fit_s, float(np.mean(values))


# ---- reporting ------------------------------------------------------------------------------------
def _median(values):
    return statistics.median(values) if values else math.nan


def _fmt(x, spec):
    if x is None or (isinstance(x, float) and math.isnan(x)):
        return "-".rjust(int(spec.split(".")[0]))
    return format(x, spec)


def run_scheme(scheme: str, sizes, seeds: int, cap: float, use_botorch: bool) -> list[dict]:
    rows, botorch_stopped = [], None
    keys = ("fit", "pred", "acc", "tau")
    for n in sizes:
        runs = {name: {k: [] for k in keys} for name in [n for n, _ in OURS] + ["ref"]}
        note = ""
        for seed in range(seeds):
            X, pairs, X_test, truth, ia, ib = make_problem(n, seed, scheme)
            for name, make in OURS:
                fit_s, pred_s, mean = run_ours(X, pairs, X_test, make)
                for key, v in zip(keys, (fit_s, pred_s, *scores(mean, truth, ia, ib))):
                    runs[name][key].append(v)
            if not use_botorch:
                continue
            if botorch_stopped is not None:
                done = len(runs["ref"]["fit"])
                stop_n, stop_s = botorch_stopped
                note = (f"PairwiseGP: {done} seed(s) only, " if done else "PairwiseGP skipped: ") + (
                    f"a fit took {stop_s:.3g} s > cap {cap:g} s" + ("" if done else f" at N={stop_n}")
                )
                continue
            fit_s, pred_s, mean = run_botorch(X, pairs, X_test)
            for key, v in zip(keys, (fit_s, pred_s, *scores(mean, truth, ia, ib))):
                runs["ref"][key].append(v)
            if fit_s > cap:
                botorch_stopped = (n, fit_s)
        row = {name: {k: _median(v) for k, v in run.items()} for name, run in runs.items()}
        for name, run in runs.items():
            row[name]["acc_seeds"] = list(run["acc"])
        row["n"], row["note"] = n, note
        rows.append(row)
        print_row(row, use_botorch)
    return rows


def print_header(scheme: str, seeds: int, use_botorch: bool) -> None:
    print(f"\n{scheme} pairs (M = N comparisons), median over {seeds} seed(s); times in seconds")
    head = f"{'N':>5} | {'ours fit':>8} {'pred':>6} {'acc':>6} {'tau':>6} | {'+weak fit':>9} {'acc':>6} {'tau':>6}"
    head += f" | {'+PGP fit':>8} {'acc':>6} {'tau':>6}"
    if use_botorch:
        head += f" | {'PairwiseGP fit':>14} {'pred':>6} {'acc':>6} {'tau':>6}"
        head += f" | {'speed-up':>8} {'+weak':>7} {'+PGP':>7}"
    print(head)
    print("-" * len(head))


def print_row(row: dict, use_botorch: bool) -> None:
    o, w, p, r = row["ours"], row["weak"], row["prior"], row["ref"]
    line = (
        f"{row['n']:>5} | {_fmt(o['fit'], '8.3f')} {_fmt(o['pred'], '6.3f')} "
        f"{_fmt(o['acc'], '6.3f')} {_fmt(o['tau'], '6.3f')}"
        f" | {_fmt(w['fit'], '9.3f')} {_fmt(w['acc'], '6.3f')} {_fmt(w['tau'], '6.3f')}"
        f" | {_fmt(p['fit'], '8.3f')} {_fmt(p['acc'], '6.3f')} {_fmt(p['tau'], '6.3f')}"
    )
    if use_botorch:
        line += f" | {_fmt(r['fit'], '14.3f')} {_fmt(r['pred'], '6.3f')} {_fmt(r['acc'], '6.3f')} "
        line += f"{_fmt(r['tau'], '6.3f')} | "
        if math.isnan(r["fit"]):
            line += f"{'-':>8} {'-':>7} {'-':>7}"
        else:
            line += f"{r['fit'] / o['fit']:7.1f}x {r['fit'] / w['fit']:6.1f}x {r['fit'] / p['fit']:6.1f}x"
        if row["note"]:
            line += f"  ({row['note']})"
    print(line, flush=True)


def print_mean_accuracy(rows: list[dict], use_botorch: bool) -> None:
    """Held-out accuracy as mean +- standard error over the seeds (the table above shows medians, which with
    few seeds follow a single seed)."""
    names = [("ours", "ours"), ("weak", "+weak"), ("prior", "+PGP")] + ([("ref", "PairwiseGP")] if use_botorch else [])
    print("accuracy, mean +- s.e. over seeds: " + ", ".join(label for _, label in names))
    for row in rows:
        cells = []
        for name, label in names:
            acc = row[name]["acc_seeds"]
            if not acc:
                cells.append(f"{label} -")
                continue
            se = statistics.stdev(acc) / math.sqrt(len(acc)) if len(acc) > 1 else math.nan
            cells.append(f"{label} {statistics.fmean(acc):.4f} +- {se:.4f}")
        print(f"{row['n']:>5} | " + " | ".join(cells), flush=True)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument(
        "--n",
        type=lambda s: tuple(int(v) for v in s.split(",")),
        default=None,
        help=f"comma-separated N values (default {','.join(map(str, FULL_N))})",
    )
    parser.add_argument("--seeds", type=int, default=None, help="seeds per N (default 5, --quick 2)")
    parser.add_argument(
        "--cap",
        type=float,
        default=60.0,
        help="seconds; once a PairwiseGP fit takes longer, PairwiseGP is skipped at larger N",
    )
    parser.add_argument("--quick", action="store_true", help="N <= 200 and 2 seeds")
    parser.add_argument("--no-reference", action="store_true", help="run only GPPreference")
    parser.add_argument("--eig-n", type=int, default=500, help="N for the active-learning cost (0 skips it)")
    args = parser.parse_args(argv)
    sizes = args.n or (QUICK_N if args.quick else FULL_N)
    if args.quick:
        sizes = tuple(n for n in sizes if n <= 200)
    seeds = args.seeds or (2 if args.quick else 5)
    use_botorch = _HAVE_BOTORCH and not args.no_reference

    print(f"python {platform.python_version()}, numpy {np.__version__}, {platform.processor() or platform.machine()}")
    pinned = "env " + ", ".join(f"{v}=1" for v in _THREAD_VARS[:3])
    if _THREADPOOL is not None:
        pinned += ", threadpoolctl limit 1"
    if _HAVE_BOTORCH:
        pinned += ", torch.set_num_threads(1)"
    print(f"threads pinned to 1 ({pinned})")
    if _HAVE_BOTORCH:
        print(
            f"reference: BoTorch {_BOTORCH_VERSION} PairwiseGP + fit_gpytorch_mll (torch {torch.__version__}); "
            f"cap {args.cap:g} s per fit"
        )
    else:
        print(
            "reference: BoTorch not installed; install it with `pip install torch==2.13.0 botorch==0.18.1` "
            "to compare against PairwiseGP"
        )

    for scheme in SCHEMES:
        print_header(scheme, seeds, use_botorch)
        rows = run_scheme(scheme, sizes, seeds, args.cap, use_botorch)
        print_mean_accuracy(rows, use_botorch)

    if args.eig_n > 0:
        ms, fit_s, mean_eig = eig_cost(args.eig_n)
        print(
            f"\nactive learning (Eq. 3.7, two warm-started refits per candidate) at N = M = {args.eig_n}: "
            f"{ms:.1f} ms per decision (mean EIG {mean_eig:.3f} nats; the fit took {fit_s:.2f} s)"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
