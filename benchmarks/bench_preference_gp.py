"""Benchmark: prefgrasp's GPPreference against BoTorch's PairwiseGP on the same synthetic data.

Utilities (``--dims``; formulas in :func:`utility`): 2-D ``R(o) = -o1 - o2^2 / 8 + 5`` of ``o1 in [0, 10]``,
``o2 in [0, 8]``; 6-D ``R(u) = 4 u1 - 3 u2^2 + 2.5 sin(pi u3) - 8 (u4 - 0.5)^2 + 3 u5 u6`` on ``[0, 1]^6`` (every
column relevant, five of the six nonlinearly); 10-D the 6-D utility of the first six columns and four irrelevant
ones. Both models see the outcomes scaled to the unit cube. ``N`` points and ``M = N`` noisy comparisons (the
winner has the larger ``R + eps``, ``eps ~ N(0, 1)`` drawn for each side), either between random pairs of points
or between consecutive points ``(i, i + 1)`` (cyclic). Both models fit their hyperparameters by maximising their
Laplace evidence: ``GPPreference.fit`` and ``fit_gpytorch_mll`` on ``PairwiseLaplaceMarginalLogLikelihood``
(BoTorch's default, which adds its hyperparameter priors). GPPreference runs as four variants: "ours", the
learner's outcome model with its default settings (``GPPreferenceConfig``: the dimension-scaled lengthscale prior,
MAP-II, one deterministic start); "plain", ``lengthscale_prior = "none"``, the thesis's evidence alone; "+weak",
the fixed weak prior ``WEAK_LENGTHSCALE_PRIOR`` (Gamma(2, 0.5) on the standardised lengthscales); "+PGP",
BoTorch's own prior (Gamma(2.4, 2.7) on the unit-cube lengthscales, its outputscale box). Reported per ``N``
(median over the seeds, then mean +- standard error of accuracy, tau and fit time): fit time, time to predict mean
and variance at 2000 held-out points (PairwiseGP is asked for one joint posterior over all of them), accuracy on
2000 held-out pairs (the ordering of the noise-free utility) and Kendall's tau between the predicted mean and the
utility; for d > 2 the fitted lengthscales per column. Also reports the cost of one active-learning decision
(Eq. 3.7, ``expected_information_gain``) at N = 500.

Threads are pinned to one (environment variables set before numpy/torch are imported, plus
threadpoolctl and ``torch.set_num_threads`` when available), so that the timings compare
algorithms, not BLAS thread counts.

    python benchmarks/bench_preference_gp.py            # 2-D, N up to 2000, 5 seeds (25-35 minutes)
    python benchmarks/bench_preference_gp.py --quick    # 2-D, N <= 200, 2 seeds (under a minute)
    python benchmarks/bench_preference_gp.py --issue    # 2-, 6-, 10-D, N = 100, 200, 400, random pairs, seeds 10-14
    python benchmarks/bench_preference_gp.py --dims 6,10 --n 100,200 --schemes random --seeds 3
    python benchmarks/bench_preference_gp.py --n 200,800 --seeds 3 --cap 30

The reference needs ``pip install torch==2.13.0 botorch==0.18.1`` (measured with the CPU wheel torch 2.13.0+cpu,
botorch 0.18.1, gpytorch 1.15.2, linear_operator 0.6.1); without it only our side runs.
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
from prefgrasp_core.components.reward_models import GPPreferenceConfig, GPPreferenceModel  # noqa: E402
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
ISSUE_N = (100, 200, 400)
ISSUE_DIMS = (2, 6, 10)
ISSUE_FIRST_SEED = 10
N_TEST = 2000
SCHEMES = ("random", "consecutive")
OUTCOME_RANGE = np.array([10.0, 8.0])
RELEVANT_6D = 6  # the 10-D utility is the 6-D one of the first 6 columns; columns 7-10 are irrelevant


# ---- data -----------------------------------------------------------------------------------
def utility(o: np.ndarray) -> np.ndarray:
    """The noise-free utility (q,) of outcomes ``o`` (q, d) in natural units.

    * d = 2: ``R(o) = -o1 - o2^2 / 8 + 5``, ``o1 in [0, 10]``, ``o2 in [0, 8]``;
    * d = 6, ``u in [0, 1]^6``: ``R(u) = 4 u1 - 3 u2^2 + 2.5 sin(pi u3) - 8 (u4 - 0.5)^2 + 3 u5 u6``
      (every column relevant; ranges 4, 3, 2.5, 2 and 3 for the interaction; u2-u6 nonlinear);
    * d = 10, ``u in [0, 1]^10``: the 6-D utility of ``u1..u6``; ``u7..u10`` are irrelevant.
    """
    d = o.shape[1]
    if d == 2:
        return -o[:, 0] - o[:, 1] ** 2 / 8.0 + 5.0
    u = o
    return (
        4.0 * u[:, 0]
        - 3.0 * u[:, 1] ** 2
        + 2.5 * np.sin(np.pi * u[:, 2])
        - 8.0 * (u[:, 3] - 0.5) ** 2
        + 3.0 * u[:, 4] * u[:, 5]
    )


def outcome_range(d: int) -> np.ndarray:
    if d == 2:
        return OUTCOME_RANGE
    if d in (6, 10):
        return np.ones(d)
    raise SystemExit(f"--dims: utilities exist for d = 2, 6 and 10, not {d}")


def outcomes(rng: np.random.Generator, q: int, d: int = 2) -> np.ndarray:
    return rng.uniform(0.0, 1.0, size=(q, d)) * outcome_range(d)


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


def make_problem(n: int, seed: int, scheme: str, d: int = 2):
    """Training inputs (N, d) and pairs (M, 2), held-out inputs (2000, d), their utility and 2000 held-out pairs;
    inputs scaled to the unit cube. The 2-D problem draws exactly what it drew before other dimensions existed."""
    extra = [] if d == 2 else [d]
    rng = np.random.default_rng([seed, n, SCHEMES.index(scheme), *extra])
    o = outcomes(rng, n, d)
    pairs = comparisons(rng, o, scheme)
    test_rng = np.random.default_rng([seed, 10_000 + n, *extra])
    o_test = outcomes(test_rng, N_TEST, d)
    ia = test_rng.integers(0, N_TEST, size=N_TEST)
    ib = (ia + test_rng.integers(1, N_TEST, size=N_TEST)) % N_TEST
    scale = outcome_range(d)
    return o / scale, pairs, o_test / scale, utility(o_test), ia, ib


def scores(mean: np.ndarray, truth: np.ndarray, ia: np.ndarray, ib: np.ndarray) -> tuple[float, float]:
    accuracy = float(np.mean(np.sign(mean[ia] - mean[ib]) == np.sign(truth[ia] - truth[ib])))
    return accuracy, float(kendalltau(mean, truth).statistic)


# ---- the models ---------------------------------------------------------------------------------
def outcome_model(d: int, **config) -> GPPreference:
    """The learner's outcome model (``GPPreferenceConfig`` defaults, overridden by ``config``) on ``d`` columns:
    ARD SE kernel on standardised inputs, ``sigma_n = 1`` fixed; ``fit`` gets no ``rng``, so only the
    deterministic start runs."""
    return GPPreferenceModel(d, GPPreferenceConfig(**config)).model


def with_pairwise_gp_prior(d: int) -> GPPreference:
    """GPPreference with PairwiseGP's default prior: Gamma(2.4, 2.7) on each lengthscale of the
    unit-cube inputs (so no standardisation), started at that prior's mode, and the signal
    variance in PairwiseGP's outputscale box (our variance is twice its outputscale, because its
    likelihood is ``Phi(f_a - f_b)`` where ours is ``Phi((f_a - f_b) / (sqrt 2 sigma_n))``)."""
    kernel = SquaredExponential(
        lengthscale=[1.4 / 2.7] * d, variance=2.0, variance_bounds=(1e-2, 4e2), lengthscale_bounds=(1e-4, 1e2)
    )
    config = GPPreferenceConfig()
    return GPPreference(
        kernel=kernel,
        noise=config.noise,
        fit_noise=config.fit_noise,
        n_restarts=config.n_restarts,
        standardize_x=False,
        hyperprior={"lengthscale": (2.4, 2.7)},
    )


#: (key, column label, factory of a GPPreference for d input columns)
OURS = (
    ("ours", "ours", outcome_model),
    ("plain", "plain", lambda d: outcome_model(d, lengthscale_prior="none")),
    ("weak", "+weak", lambda d: outcome_model(d, lengthscale_prior=WEAK_LENGTHSCALE_PRIOR)),
    ("prior", "+PGP", with_pairwise_gp_prior),
)
LABELS = {key: label for key, label, _ in OURS} | {"ref": "PairwiseGP"}


def unit_lengthscales(model: GPPreference) -> np.ndarray:
    """The fitted lengthscales (d,) in unit-cube input units (the model may see standardised columns)."""
    kernel = model.kernel_
    assert isinstance(kernel, SquaredExponential)
    scaler = model._scaler
    return kernel.lengthscale * (scaler.scale_ if scaler is not None else 1.0)


def run_ours(X, pairs, X_test, make):
    t0 = time.perf_counter()
    model = make(X.shape[1]).fit(X, pairs)
    t1 = time.perf_counter()
    mean, _ = model.predict(X_test)
    t2 = time.perf_counter()
    return t1 - t0, t2 - t1, mean, unit_lengthscales(model)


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
        lengthscales = model.covar_module.base_kernel.lengthscale.detach().numpy().ravel()
    return t1 - t0, t2 - t1, mean, lengthscales


# ---- active-learning criterion ------------------------------------------------------------------
def eig_cost(n: int = 500, n_candidates: int = 50, seed: int = 0) -> tuple[float, float, float]:
    """Fit at ``n`` points / ``n`` random comparisons (2-D), then time Eq. 3.7 for random candidate pairs.

    Returns (ms per decision, fit seconds, mean EIG in nats)."""
    X, pairs, *_ = make_problem(n, seed, "random")
    model = outcome_model(2).fit(X, pairs)
    t0 = time.perf_counter()
    model = outcome_model(2).fit(X, pairs)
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
KEYS = ("fit", "pred", "acc", "tau")


def _median(values):
    return statistics.median(values) if values else math.nan


def _fmt(x, spec):
    if x is None or (isinstance(x, float) and math.isnan(x)):
        return "-".rjust(int(spec.split(".")[0]))
    return format(x, spec)


def _mean_se(values, spec):
    if not values:
        return "-"
    se = statistics.stdev(values) / math.sqrt(len(values)) if len(values) > 1 else math.nan
    return f"{format(statistics.fmean(values), spec)} +- {format(se, spec)}"


def run_scheme(scheme: str, d: int, sizes, seeds, cap: float, use_botorch: bool) -> list[dict]:
    rows, botorch_stopped = [], None
    for n in sizes:
        runs = {name: {k: [] for k in (*KEYS, "ls")} for name in [*[key for key, _, _ in OURS], "ref"]}
        note = ""
        for seed in seeds:
            X, pairs, X_test, truth, ia, ib = make_problem(n, seed, scheme, d)
            for name, _, make in OURS:
                fit_s, pred_s, mean, ls = run_ours(X, pairs, X_test, make)
                for key, v in zip((*KEYS, "ls"), (fit_s, pred_s, *scores(mean, truth, ia, ib), ls)):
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
            fit_s, pred_s, mean, ls = run_botorch(X, pairs, X_test)
            for key, v in zip((*KEYS, "ls"), (fit_s, pred_s, *scores(mean, truth, ia, ib), ls)):
                runs["ref"][key].append(v)
            if fit_s > cap:
                botorch_stopped = (n, fit_s)
        row = {name: {k: _median(v) for k, v in run.items() if k != "ls"} for name, run in runs.items()}
        for name, run in runs.items():
            row[name]["seeds"] = run
        row["n"], row["note"] = n, note
        rows.append(row)
        print_row(row, use_botorch)
    return rows


def _names(use_botorch: bool) -> list[str]:
    return [key for key, _, _ in OURS] + (["ref"] if use_botorch else [])


def print_header(scheme: str, d: int, seeds, use_botorch: bool) -> None:
    print(
        f"\n{d}-D utility, {scheme} pairs (M = N comparisons), median over seeds {seeds[0]}-{seeds[-1]}; "
        "times in seconds; speed-up = PairwiseGP fit / our fit"
    )
    head = f"{'N':>5}"
    for name in _names(use_botorch):
        label = LABELS[name]
        head += f" | {label + ' fit':>{max(8, len(label) + 4)}} {'pred':>6} {'acc':>6} {'tau':>6}"
    if use_botorch:
        head += " | speed-up " + " ".join(f"{LABELS[key]:>7}" for key, _, _ in OURS)
    print(head)
    print("-" * len(head))


def print_row(row: dict, use_botorch: bool) -> None:
    line = f"{row['n']:>5}"
    for name in _names(use_botorch):
        r, label = row[name], LABELS[name]
        line += f" | {_fmt(r['fit'], f'{max(8, len(label) + 4)}.3f')} {_fmt(r['pred'], '6.3f')}"
        line += f" {_fmt(r['acc'], '6.3f')} {_fmt(r['tau'], '6.3f')}"
    if use_botorch:
        ref = row["ref"]["fit"]
        line += " | " + " " * 8
        for key, _, _ in OURS:
            line += f" {'-':>7}" if math.isnan(ref) else f" {ref / row[key]['fit']:6.1f}x"
        if row["note"]:
            line += f"  ({row['note']})"
    print(line, flush=True)


def print_means(rows: list[dict], use_botorch: bool) -> None:
    """Accuracy, Kendall tau and fit time as mean +- standard error over the seeds (the medians above follow a
    single seed when there are few)."""
    for key, what, spec in (
        ("acc", "held-out accuracy", ".4f"),
        ("tau", "Kendall tau", ".4f"),
        ("fit", "fit s", ".3f"),
    ):
        print(f"{what}, mean +- s.e. over seeds:")
        for row in rows:
            cells = [f"{LABELS[name]} {_mean_se(row[name]['seeds'][key], spec)}" for name in _names(use_botorch)]
            print(f"{row['n']:>5} | " + " | ".join(cells), flush=True)


def print_lengthscales(rows: list[dict], d: int, use_botorch: bool) -> None:
    """Per-column fitted lengthscales (unit-cube units), median over the seeds."""
    relevant = d if d != 10 else RELEVANT_6D
    print(f"fitted lengthscales (unit-cube units), median over seeds; columns 1-{relevant} relevant", end="")
    print(f", {relevant + 1}-{d} irrelevant" if relevant < d else "")
    for row in rows:
        for name in _names(use_botorch):
            ls = row[name]["seeds"]["ls"]
            if not ls:
                continue
            med = np.median(np.vstack(ls), axis=0)
            print(f"{row['n']:>5} {LABELS[name]:>10} | " + " ".join(f"{v:7.3g}" for v in med), flush=True)


def _ints(s: str) -> tuple[int, ...]:
    return tuple(int(v) for v in s.split(","))


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--n", type=_ints, default=None, help=f"comma-separated N values (default {FULL_N})")
    parser.add_argument("--dims", type=_ints, default=(2,), help="comma-separated utility dimensions: 2, 6, 10")
    parser.add_argument("--schemes", default=",".join(SCHEMES), help="comma-separated: random, consecutive")
    parser.add_argument("--seeds", type=int, default=None, help="seeds per N (default 5, --quick 2)")
    parser.add_argument("--first-seed", type=int, default=None, help="first seed (default 0, --issue 10)")
    parser.add_argument(
        "--cap",
        type=float,
        default=60.0,
        help="seconds; once a PairwiseGP fit takes longer, PairwiseGP is skipped at larger N",
    )
    parser.add_argument("--quick", action="store_true", help="N <= 200 and 2 seeds")
    parser.add_argument(
        "--issue",
        action="store_true",
        help=f"dims {ISSUE_DIMS}, N {ISSUE_N}, random pairs, 5 seeds from {ISSUE_FIRST_SEED}, no EIG timing",
    )
    parser.add_argument("--no-reference", action="store_true", help="run only GPPreference")
    parser.add_argument("--eig-n", type=int, default=None, help="N for the active-learning cost (0 skips it)")
    args = parser.parse_args(argv)
    if args.issue:
        dims, sizes, schemes = ISSUE_DIMS, args.n or ISSUE_N, ("random",)
        first_seed = ISSUE_FIRST_SEED if args.first_seed is None else args.first_seed
        eig_n = args.eig_n or 0
    else:
        dims, sizes, schemes = args.dims, args.n or (QUICK_N if args.quick else FULL_N), tuple(args.schemes.split(","))
        first_seed, eig_n = args.first_seed or 0, 500 if args.eig_n is None else args.eig_n
    if args.quick:
        sizes = tuple(n for n in sizes if n <= 200)
    for d in dims:
        outcome_range(d)
    if not set(schemes) <= set(SCHEMES):
        raise SystemExit(f"--schemes: choose from {', '.join(SCHEMES)}")
    seeds = tuple(range(first_seed, first_seed + (args.seeds or (2 if args.quick else 5))))
    use_botorch = _HAVE_BOTORCH and not args.no_reference

    print(f"python {platform.python_version()}, numpy {np.__version__}, {platform.processor() or platform.machine()}")
    pinned = "env " + ", ".join(f"{v}=1" for v in _THREAD_VARS[:3])
    if _THREADPOOL is not None:
        pinned += ", threadpoolctl limit 1"
    if _HAVE_BOTORCH:
        pinned += ", torch.set_num_threads(1)"
    print(f"threads pinned to 1 ({pinned})")
    prior = GPPreferenceConfig().lengthscale_prior
    print(f"ours = the outcome model's defaults (lengthscale_prior = {prior!r}); plain = lengthscale_prior 'none'")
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

    for d in dims:
        for scheme in schemes:
            print_header(scheme, d, seeds, use_botorch)
            rows = run_scheme(scheme, d, sizes, seeds, args.cap, use_botorch)
            print_means(rows, use_botorch)
            if d > 2:
                print_lengthscales(rows, d, use_botorch)

    if eig_n > 0:
        ms, fit_s, mean_eig = eig_cost(eig_n)
        print(
            f"\nactive learning (Eq. 3.7, two warm-started refits per candidate) at N = M = {eig_n}: "
            f"{ms:.1f} ms per decision (mean EIG {mean_eig:.3f} nats; the fit took {fit_s:.2f} s)"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
