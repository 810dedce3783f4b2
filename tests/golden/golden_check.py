"""Golden check: shortened runs of the two reference experiments must reproduce, bit for bit, the event sequence and
``summary.json`` recorded in ``tests/golden/*.jsonl.gz`` (a behaviour-preserving change keeps them equal).

    python tests/golden/golden_check.py                 # compare both cases, print the verdict per case
    python tests/golden/golden_check.py --case ball_throw
    python tests/golden/golden_check.py --update        # re-record (only for a change that is meant to alter results)

Floating-point results depend on the CPU, the BLAS build and the SIMD kernels that numpy dispatches to at run time
(one CPU model name covers hosts with and without AVX-512, whose transcendental functions differ in the last bit), so
the recordings are bit-exact only on the kind of machine that made them. Each kind has its records in
``records/<kind>/`` beside its ``machine.json`` (CPU model, BLAS kernels, numpy's dispatched SIMD targets, numpy and
scipy versions); a check uses the kind whose fingerprint equals this machine's (or, for a record made before a field
was fingerprinted, agrees on every field it has); with none the test is skipped and the script warns. ``--update``
records this machine's kind, at a commit whose behaviour is the reference (check first that the commit reproduces
the records of a kind it matches, or an older commit's records made on this machine).

A case whose example config has changed since its recording runs a frozen copy of the recorded config
(``tests/golden/configs/``), so that the check keeps measuring the code, not the example.

Wall-clock fields (``time`` of every event, timings inside ``info``), the provenance (commit, package versions) and
the config file's directory (``config_dir``) are dropped before comparing; everything else —
contexts, omegas, outcomes, questions, answers, model and policy updates, evaluations — is compared exactly.
"""

from __future__ import annotations

import argparse
import gzip
import hashlib
import json
import sys
import tempfile
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parents[1]
RECORDS = HERE / "records"

#: case -> (config, --set overrides, variant or None)
CASES = {
    "ball_throw": ("examples/ball_throw.toml", ["rollouts=100", "evaluation.every=25"], None),
    "ball_throw_no_orm": (
        "examples/ball_throw_baselines.toml",
        ["rollouts=60", "trials=1", "evaluation.every=30"],
        "no_orm",
    ),
    "ball_throw_informative": (
        "tests/golden/configs/ball_throw_active.toml",  # frozen: the example's variants have changed since
        ["rollouts=60", "trials=1", "evaluation.every=30"],
        "informative_0_3",
    ),
    "grasp_known": (
        "tests/golden/configs/grasp_known.toml",  # frozen: the example's default gate has changed since
        ["rollouts=40", "trials=1", "workers=1", "evaluation.every=20"],
        "ours",
    ),
    "grasp_known_additive": (
        "tests/golden/configs/grasp_known.toml",
        ["rollouts=24", "trials=1", "workers=1", "evaluation.every=24"],
        "additive",
    ),
}

# Wall-clock fields, the provenance (git commit, package versions), which changes with every commit, and the config
# file's directory (a path on the machine that ran it).
_WALL_CLOCK = {"time", "query_wait_s", "wall_s", "elapsed_s", "seconds", "provenance", "config_dir"}
# Keys of an event line that are not results: "chk", the line's checksum, covers the line's wall-clock "time" (so it
# differs in every run, and comparing it would compare the clock); "resolved", the start event's config with every
# default filled in, is a function of the compared "config" and of the code's defaults (comparing it would make
# every new config option a difference, with the same events). Both are checked where they matter: by the tests
# of the event log and of resume.
_NOT_RESULTS = {"chk", "resolved"}


def _canonical(obj):
    if isinstance(obj, dict):
        return {k: _canonical(v) for k, v in obj.items() if k not in _WALL_CLOCK}
    if isinstance(obj, list):
        return [_canonical(v) for v in obj]
    return obj


def run_case(name: str, workdir: Path) -> list[dict]:
    """Run one shortened case; its canonical record: every event, then the summary."""
    from prefgrasp_core.experiment import run_experiment

    config, overrides, variant = CASES[name]
    out = workdir / name
    kwargs = {"variants": [variant]} if variant else {}
    run_experiment(ROOT / config, out=out, overrides=overrides, progress=False, **kwargs)
    trial_dir = out / "variants" / variant / "trial-0" if variant else out
    if not (trial_dir / "events.jsonl").exists():
        trial_dir = next(p.parent for p in out.rglob("events.jsonl"))
    events = [json.loads(line) for line in (trial_dir / "events.jsonl").read_text().splitlines() if line.strip()]
    summary = json.loads((trial_dir / "summary.json").read_text())
    events = [{k: v for k, v in e.items() if k not in _NOT_RESULTS} for e in events]
    return [_canonical(e) for e in events] + [{"type": "summary.json", "summary": _canonical(summary)}]


def fingerprint() -> dict:
    """What bit-exact floating-point results depend on: CPU, BLAS kernels, numpy and scipy."""
    import platform

    import numpy
    import scipy
    import scipy.linalg  # noqa: F401  (loads scipy's BLAS so that it is listed)
    from threadpoolctl import threadpool_info

    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    blas = sorted({f"{i.get('internal_api')} {i.get('version')} {i.get('architecture')}" for i in threadpool_info()})
    return {
        "machine": platform.machine(),
        "cpu": cpu,
        "blas": blas,
        "simd": _numpy_simd(),
        "numpy": numpy.__version__,
        "scipy": scipy.__version__,
    }


def _numpy_simd() -> list[str]:
    """The SIMD targets numpy dispatches to on this CPU (its baseline and the dispatched ones the CPU supports)."""
    try:
        from numpy._core._multiarray_umath import __cpu_baseline__, __cpu_dispatch__, __cpu_features__
    except ImportError:  # pragma: no cover - numpy without runtime dispatch information
        return []
    return list(__cpu_baseline__) + [t for t in __cpu_dispatch__ if __cpu_features__.get(t)]


def _kind(fp: dict) -> str:
    return hashlib.sha256(json.dumps(fp, sort_keys=True).encode()).hexdigest()[:12]


def _known_kinds() -> list[tuple[Path, dict]]:
    return [(p.parent, json.loads(p.read_text())) for p in sorted(RECORDS.glob("*/machine.json"))]


def records_dir() -> Path | None:
    """The records of this machine's kind: equal fingerprints first, else a record whose every field agrees."""
    have = fingerprint()
    kinds = _known_kinds()
    for path, want in kinds:
        if want == have:
            return path
    for path, want in kinds:
        if all(have.get(k) == v for k, v in want.items()):
            return path
    return None


def same_machine() -> tuple[bool, str]:
    """Whether golden records of this machine's kind exist (and, if not, what the recorded kinds are)."""
    if records_dir() is not None:
        return True, ""
    kinds = [want for _, want in _known_kinds()]
    return False, f"no records for this machine {fingerprint()}; recorded kinds: {kinds or 'none'}"


def _path(name: str) -> Path:
    found = records_dir()
    if found is None:
        raise FileNotFoundError(same_machine()[1])
    return found / f"{name}.jsonl.gz"


def _lines(record: list[dict]) -> list[str]:
    return [json.dumps(e, sort_keys=True) for e in record]


def compare(name: str, record: list[dict]) -> str | None:
    """None if the record equals the stored one, else where they first differ."""
    want = gzip.decompress(_path(name).read_bytes()).decode().splitlines()
    got = _lines(record)
    for i, (a, b) in enumerate(zip(want, got)):
        if a != b:
            return f"{name}: line {i} differs\n  golden: {a[:600]}\n  now:    {b[:600]}"
    if len(want) != len(got):
        return f"{name}: {len(got)} lines now, {len(want)} in the golden record"
    return None


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--case", action="append", choices=sorted(CASES), help="default: every case")
    ap.add_argument("--update", action="store_true", help="re-record the golden files")
    args = ap.parse_args(argv)
    failed = 0
    if args.update:
        target = RECORDS / _kind(fingerprint())
        target.mkdir(parents=True, exist_ok=True)
        (target / "machine.json").write_text(json.dumps(fingerprint(), indent=1) + "\n")
    else:
        same, why = same_machine()
        if not same:
            print(f"no golden records for this kind of machine (results are bit-exact only on it): {why}")
            print("record them with --update at a commit whose behaviour is the reference")
            return 1
    with tempfile.TemporaryDirectory() as tmp:
        for name in args.case or list(CASES):
            record = run_case(name, Path(tmp))
            if args.update:
                target = RECORDS / _kind(fingerprint()) / f"{name}.jsonl.gz"
                target.write_bytes(gzip.compress(("\n".join(_lines(record)) + "\n").encode(), mtime=0))
                print(f"{name}: recorded {len(record)} lines")
                continue
            diff = compare(name, record)
            print(f"{name}: {'identical' if diff is None else 'DIFFERENT'} ({len(record)} lines)")
            if diff:
                print(diff)
                failed += 1
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
