"""Benchmark: the ICP candidate generator's registration (two engines, exhaustive and coarse search), candidates per
second of every installed candidate generator on the grasping task, and cold ICP candidates per (type, object).

1. Registration ([d_ij, H_ij] = ICP(p_i, C_j) of Algorithm 2, thesis §3.3.1): kiss-icp (``Registrar``) against
   trimesh (``TrimeshRegistrar``), both with their defaults (inlier radius r = 4 mm, the same 8 starting poses,
   the same matching error d and early stop at d <= r/4), on the SAME matches. Per match: a target patch = the
   points of an object's cloud (the contact database's cloud, about 3 mm spacing) within 25 mm of a random
   surface point of one of the 6 known objects, drawn again until the patch's surface determines its pose (it
   holds a corner or a rim, see ``pose_determined``: on a plane or a cylinder's side alone the true pose is not
   recoverable by any engine once the points are resampled); a source = that patch moved by a known random rigid
   transform (rotation by U(0, --max-angle) about a uniform random axis, shift U(0, --max-shift) in a random direction).
   "clean": the source is the patch's own points; "noisy": an independent sample of the same surface within
   20 mm of the centre, plus 0.5 mm Gaussian noise per coordinate. Errors compare the estimated pose with the true
   one: rotation = angle of R_est R_true^T (deg), translation = distance (mm) between where the two poses put the
   source's centroid. For the revolved objects (category cylinder or bottle) rotation about the object's axis maps
   its surface onto itself, so the best such rotation is factored out first (a symmetry-aware error, as in the BOP
   benchmark). success = rotation < 2 deg and translation < 2 mm; ms/match includes preparing the target. Rows:
   "kiss-icp" and "trimesh" register from the 8 starting poses (the exhaustive search); "coarse" is the ICP
   generator's default search -- the batched coarse alignment from the same 8 starts, then kiss-icp's refinement at
   its finest level (:mod:`prefgrasp_candidates_icp.search`).
2. Candidates per second on the grasping task (the 6 known objects, MuJoCo backend) for each candidate generator
   in the component registry ("task", "icp", "antipodal", ...; a missing one is named and skipped), n = 5 per
   call, per grasp type: the generator's first call (for "icp" the first call of all also seeds the contact
   databases from the 36 demonstrations), first calls on the other objects, then a repeat call on every object
   (what a cache of the generator's serves). A generator whose config offers an ``engine`` choice is measured
   once per engine. ``--density`` sets the clouds of part 1 only.
3. Cold ICP candidates per (grasp type, object): the contact databases are seeded once from the demonstrations (not
   timed); then per (type, object) a NEW generator (nothing prepared, nothing cached) makes one call for n = 5
   candidates, with the default search ("coarse") and, in the same process on the same patches (same pool centres,
   same draw), the exhaustive search of earlier versions ("exhaustive", ``--old``). Printed: candidates per second
   (wall clock and process CPU time), the best candidate's d (mm) for both, and the new best's normalised d = d / (2r).
   Below the table, the paired difference of d (new - old) over every patch both returned: its registration accuracy
   on the generator's own patches.

    python benchmarks/bench_candidates.py            # 10 matches per object and condition, all 6 objects; cold ICP
                                                     # on all 18 (type, object), old search too (5-15 min)
    python benchmarks/bench_candidates.py --old none # the cold table without the (slow) exhaustive search
    python benchmarks/bench_candidates.py --quick    # smoke test (< 1 min): 2 matches per object; candidates on one
                                                     # object, "icp" on one grasp type with 2 templates only; cold
                                                     # ICP on one object, the old search on one type
    python benchmarks/bench_candidates.py --seed 3 --matches 20 --max-angle 45 --density 5e5 --no-candidates

Reading the tables: medians say how precisely each engine converges, the 90th percentile and the success rate how
often it falls into a wrong minimum; d is what Algorithm 2 ranks templates by, so a low d with a large pose error
is a wrong match the generator would accept. Timings are wall clock on one thread.
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ[_var] = "1"

import argparse  # noqa: E402
import platform  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
import typing  # noqa: E402
from importlib import metadata  # noqa: E402

import numpy as np  # noqa: E402

from prefgrasp_candidates_icp.registration import Registrar, transform  # noqa: E402
from prefgrasp_candidates_icp.search import CoarseSearch  # noqa: E402
from prefgrasp_candidates_icp.templates import Template  # noqa: E402
from prefgrasp_candidates_icp.trimesh_engine import TrimeshRegistrar  # noqa: E402
from prefgrasp_core.errors import InvalidData  # noqa: E402
from prefgrasp_scene.contact_db import DEFAULT_DENSITY, ContactDatabase  # noqa: E402
from prefgrasp_scene.grasp import GRASP_TYPES  # noqa: E402

PATCH_RADIUS = 0.025  # m, target patch
SOURCE_RADIUS = 0.020  # m, the noisy source's region (inside the target patch)
NOISE = 0.0005  # m, std of the noisy source's Gaussian noise
SUCCESS_DEG, SUCCESS_MM = 2.0, 2.0
N_CANDIDATES = 5
REVOLVED = ("cylinder", "bottle")
STABILITY = 0.03  # smallest / largest eigenvalue of a patch's scatter; observed: 0 (plane, edge, side) or >= 0.05
GENERATORS_FIRST = ("task", "icp", "antipodal")
QUICK_ICP_TEMPLATES = 2


# ---- registration ------------------------------------------------------------------------------------------
def random_rotation(rng: np.random.Generator, max_deg: float) -> np.ndarray:
    axis = rng.normal(size=3)
    axis /= np.linalg.norm(axis)
    a = np.deg2rad(rng.uniform(0.0, max_deg))
    K = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return np.eye(3) + np.sin(a) * K + (1 - np.cos(a)) * K @ K


def moved(points: np.ndarray, R: np.ndarray, shift: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """points mapped by x -> R (x - mu) + mu + shift, and the true pose (4, 4) that maps them back."""
    mu = points.mean(axis=0)
    back = np.eye(4)
    back[:3, :3] = R.T
    back[:3, 3] = mu - R.T @ (mu + shift)
    return (points - mu) @ R.T + mu + shift, back


def pose_errors(T_est: np.ndarray, T_true: np.ndarray, source_centroid: np.ndarray, revolved: bool):
    """(rotation error deg, translation error mm) of E = T_est T_true^-1 at the true place of the source's centroid;
    for a revolved object, after removing the rotation about the object's z axis closest to E."""
    E = T_est @ np.linalg.inv(T_true)
    if revolved:
        R = E[:3, :3]
        phi = np.arctan2(R[1, 0] - R[0, 1], R[0, 0] + R[1, 1])  # argmax_phi trace(Rz(-phi) R)
        Rz = np.eye(4)
        Rz[:2, :2] = [[np.cos(phi), np.sin(phi)], [-np.sin(phi), np.cos(phi)]]  # Rz(-phi)
        E = Rz @ E
    rot = np.degrees(np.arccos(np.clip((np.trace(E[:3, :3]) - 1) / 2, -1.0, 1.0)))
    y = transform(T_true, source_centroid[None])[0]
    return float(rot), 1000.0 * float(np.linalg.norm(transform(E, y[None])[0] - y))


def pose_determined(points: np.ndarray, normals: np.ndarray, revolved: bool) -> bool:
    """Whether a patch's surface fixes its pose (up to the object's rotation about its axis if ``revolved``).

    Linearised point-to-plane residuals of a small twist (L w, v) about the centroid c, L = the patch radius:
    r_i = a_i . (L w, v) with a_i = [(x_i - c) / L x n_i, n_i]; the pose is determined when the 6 x 6 scatter
    (1/m) sum a_i a_i^T -- less the symmetric twist (L e_z, e_z x c) for a revolved object -- has smallest / largest
    eigenvalue above STABILITY (Gelfand et al. 2003's geometric stability). A plane, an edge or a cylinder's side
    alone fail; a patch holding a corner or a rim passes."""
    c = points.mean(axis=0)
    A = np.hstack([np.cross((points - c) / PATCH_RADIUS, normals), normals])
    M = A.T @ A / len(points)
    if revolved:
        z = np.array([0.0, 0.0, 1.0])
        sym = np.concatenate([PATCH_RADIUS * z, np.cross(z, c)])
        sym /= np.linalg.norm(sym)
        Q = np.linalg.svd(np.eye(6) - np.outer(sym, sym))[0][:, :5]  # orthonormal basis of the complement
        M = Q.T @ M @ Q
    ev = np.linalg.eigvalsh(M)
    return bool(ev[0] > STABILITY * ev[-1])


def make_matches(
    objects, per_object: int, seed: int, max_deg: float, max_shift: float, density: float = DEFAULT_DENSITY
) -> list[dict]:
    """The same list of (object, condition, source, target, true pose) for every engine."""
    clouds = ContactDatabase("pinch", seed=seed, density=density)  # the generator's own kind of cloud
    resampled = ContactDatabase("pinch", seed=seed + 1, density=density)  # an independent sample of each surface
    matches = []
    for oi, obj in enumerate(objects):
        rng = np.random.default_rng([seed, oi])
        P, N = clouds.object_cloud(obj)
        Q, _ = resampled.object_cloud(obj)
        revolved = obj.category in REVOLVED
        for _ in range(per_object):
            for _attempt in range(1000):
                centre = P[rng.integers(len(P))]
                inside = np.linalg.norm(P - centre, axis=1) < PATCH_RADIUS
                if pose_determined(P[inside], N[inside], revolved):
                    break
            else:
                raise InvalidData(f"no patch of {obj.name!r} in 1000 draws has a pose its surface determines")
            target = P[inside]
            region = Q[np.linalg.norm(Q - centre, axis=1) < SOURCE_RADIUS]
            for condition, points in (("clean", target), ("noisy", region + rng.normal(0.0, NOISE, region.shape))):
                shift = rng.normal(size=3)
                shift *= rng.uniform(0.0, max_shift) / np.linalg.norm(shift)
                source, truth = moved(points, random_rotation(rng, max_deg), shift)
                matches.append(
                    {
                        "object": obj.name,
                        "revolved": revolved,
                        "condition": condition,
                        "source": source,
                        "target": target,
                        "truth": truth,
                    }
                )
    return matches


class CoarseThenKiss:
    """The ICP generator's default search on one source (a one-template set): the batched coarse alignment from the
    starting poses, then kiss-icp at its finest level (``register`` like the engines')."""

    def __init__(self):
        self.registrar = Registrar()
        self.search = CoarseSearch()

    def register(self, source, target):
        source = np.asarray(source, float)
        template = Template(source, np.zeros(len(source), int), source[:2].copy(), np.eye(3)[:2].copy(), "bench")
        _, match = self.search.matcher(self.registrar, [template]).best(self.registrar.target(target))
        return match


def run_engine(engine, matches) -> list[dict]:
    engine.register(matches[0]["source"], matches[0]["target"])  # warm-up (imports, first allocations)
    out = []
    for m in matches:
        t0 = time.perf_counter()
        fit = engine.register(m["source"], m["target"])
        ms = 1e3 * (time.perf_counter() - t0)
        rot, trans = pose_errors(fit.pose, m["truth"], m["source"].mean(axis=0), m["revolved"])
        out.append(
            {"rot": rot, "trans": trans, "d": 1e3 * fit.error, "ms": ms, "ok": rot < SUCCESS_DEG and trans < SUCCESS_MM}
        )
    return out


def registration_table(matches, engines, objects) -> None:
    results = {name: run_engine(engine, matches) for name, engine in engines.items()}
    head = (
        f"{'condition':9} {'engine':9} | {'rot med':>8} {'p90':>7} | {'trans med':>9} {'p90':>7} | "
        f"{'d med':>6} {'p90':>6} | {'success':>7} | {'ms/match':>8}"
    )
    print(head)
    print(f"{'':9} {'':9} | {'(deg)':>16} | {'(mm)':>17} | {'(mm)':>13} | {'':>7} | {'median':>8}")
    print("-" * len(head))
    for condition in ("clean", "noisy"):
        idx = [i for i, m in enumerate(matches) if m["condition"] == condition]
        for name, res in results.items():
            r = [res[i] for i in idx]
            col = {k: np.array([x[k] for x in r], float) for k in ("rot", "trans", "d", "ms", "ok")}
            q = lambda k, p, col=col: float(np.percentile(col[k], p))  # noqa: E731
            print(
                f"{condition:9} {name:9} | {q('rot', 50):8.3f} {q('rot', 90):7.3f} | {q('trans', 50):9.3f} "
                f"{q('trans', 90):7.3f} | {q('d', 50):6.3f} {q('d', 90):6.3f} | {col['ok'].mean():7.0%} | "
                f"{q('ms', 50):8.1f}"
            )
    print("\nsuccess by object (clean / noisy):")
    for name, res in results.items():
        parts = []
        for obj in objects:
            rate = []
            for condition in ("clean", "noisy"):
                ok = [
                    res[i]["ok"]
                    for i, m in enumerate(matches)
                    if m["object"] == obj.name and m["condition"] == condition
                ]
                rate.append(f"{sum(ok)}/{len(ok)}")
            parts.append(f"{obj.name} {' / '.join(rate)}")
        print(f"  {name:9} " + ", ".join(parts))


# ---- candidate generators ------------------------------------------------------------------------------------
def generator_variants(registry, names, quick: bool) -> list[tuple[str, str, dict]]:
    """(label, registry name, config params) to measure: each generator with its defaults and, if its config has an
    ``engine`` choice (an ICP engine option), once per engine."""
    out = []
    for name in names:
        params = {"max_templates": QUICK_ICP_TEMPLATES} if quick and name == "icp" else {}
        model = registry["candidate_generators"].get(name).config_model()
        field = getattr(model, "model_fields", {}).get("engine")
        engines = _choices(field.annotation) if field is not None else ()
        if engines and not quick:
            out += [(f"{name}/{e}", name, {**params, "engine": e}) for e in engines]
        else:
            out.append((name, name, params))
    return out


def _choices(annotation) -> list[str]:
    """The names a choice field accepts: a Literal's values, or the ``type`` tags of a discriminated union's members."""
    out = []
    for arg in typing.get_args(annotation):
        tag = getattr(arg, "model_fields", {}).get("type")
        out += typing.get_args(tag.annotation) if tag is not None else [arg] if isinstance(arg, str) else []
    return out


def build_generator(registry, name: str, params: dict):
    """The generator ``name`` from the component registry, its config model's defaults updated by ``params``."""
    entry = registry["candidate_generators"].get(name)
    model = entry.config_model()
    return entry.load()(model(**params) if model is not None else None)


def time_calls(gen, task, k: int, objects, rng) -> dict:
    """Seconds of the first call, of the first calls on the other objects, and of a repeat call on each object."""
    times = {"first": [], "new": [], "repeat": []}
    for first_kind, rest_kind in (("first", "new"), ("repeat", "repeat")):
        for i, obj in enumerate(objects):
            t0 = time.perf_counter()
            cands = gen.generate(task, task.context_for(obj), k, N_CANDIDATES, rng)
            times[first_kind if i == 0 else rest_kind].append(time.perf_counter() - t0)
            if len(cands) != N_CANDIDATES:
                raise InvalidData(f"asked for {N_CANDIDATES} candidates, got {len(cands)}")
    return times


def _rate(seconds: list[float]) -> str:
    if not seconds:
        return f"{'-':>16}"
    return f"{len(seconds):2d} x {N_CANDIDATES * len(seconds) / sum(seconds):10.1f}/s"


def candidates_table(quick: bool, seed: int) -> None:
    from prefgrasp_core.plugins import get_registry

    registry = get_registry()
    installed = registry["candidate_generators"].names()
    names = [n for n in GENERATORS_FIRST if n in installed] + [n for n in installed if n not in GENERATORS_FIRST]
    for missing in (n for n in GENERATORS_FIRST if n not in installed):
        print(f"candidate generator {missing!r} is not installed: skipped")
    t0 = time.perf_counter()
    entry = registry["tasks"].get("grasping")
    task = entry.load()(entry.config_model()(include_extras=False), registry)
    print(
        f"grasping task ({len(task.objects)} objects, simulator {type(task.simulator).__name__}) built in "
        f"{time.perf_counter() - t0:.1f} s; n = {N_CANDIDATES} candidates per call"
    )
    objects = task.objects[:1] if quick else task.objects
    head = f"{'generator':14} {'grasp type':12} | {'first call':>10} | {'other objects':>16} | {'repeat calls':>16} |"
    print(head)
    print(f"{'':14} {'':12} | {'(s)':>10} | {'calls x cand/s':>16} | {'calls x cand/s':>16} |")
    print("-" * len(head))
    for gi, (label, name, params) in enumerate(generator_variants(registry, names, quick)):
        gen = build_generator(registry, name, params)
        for k in range(1) if quick and name == "icp" else range(len(GRASP_TYPES)):
            rng = np.random.default_rng([seed, gi, k])
            try:
                t = time_calls(gen, task, k, objects, rng)
            except InvalidData as exc:
                print(f"{label:14} {GRASP_TYPES[k]:12} | no candidates: {str(exc)[:100]}")
                continue
            print(
                f"{label:14} {GRASP_TYPES[k]:12} | {t['first'][0]:10.3f} | {_rate(t['new'])} | {_rate(t['repeat'])} |",
                flush=True,
            )
    if "icp" in names:
        print(
            "(icp: the first call of a generator also seeds the contact databases from the task's demonstrations"
            + (f"; --quick: first grasp type only, at most {QUICK_ICP_TEMPLATES} templates)" if quick else ")")
        )


# ---- cold ICP candidates -----------------------------------------------------------------------------------
def _cold_call(registry, dbs, task, obj, k: int, seed: int, search: str) -> tuple[float, float, list]:
    """(wall s, CPU s, candidates) of the first call of a new ICP generator with ``search`` for type k on ``obj``."""
    from prefgrasp_candidates_icp.generator import ICPCandidates, ICPConfig

    gen = ICPCandidates(ICPConfig(search=search), databases=dbs)
    rng = np.random.default_rng([seed, k])
    t0, c0 = time.perf_counter(), time.process_time()
    cands = gen.generate(task, task.context_for(obj), k, N_CANDIDATES, rng)
    return time.perf_counter() - t0, time.process_time() - c0, cands


def cold_icp_table(quick: bool, seed: int, old: str) -> None:
    from prefgrasp_core.plugins import get_registry
    from prefgrasp_scene import contact_db

    registry = get_registry()
    if "icp" not in registry["candidate_generators"].names():
        print("candidate generator 'icp' is not installed: skipped")
        return
    entry = registry["tasks"].get("grasping")
    task = entry.load()(entry.config_model()(include_extras=False), registry)
    t0 = time.perf_counter()
    dbs = contact_db.seed_from_demonstrations(task, seed=0)
    print(
        f"contact databases seeded from the demonstrations in {time.perf_counter() - t0:.1f} s (not timed below): "
        + ", ".join(f"{g} {len(db)} entries" for g, db in dbs.items())
        + f"; n = {N_CANDIDATES} per call, a new generator per call"
    )
    objects = task.objects[:1] if quick else task.objects
    head = (
        f"{'grasp type':12} {'object':15} | {'coarse cand/s':>13} {'(CPU)':>7} {'best d':>7} {'d/2r':>5} | "
        f"{'exhaustive cand/s':>17} {'(CPU)':>7} {'best d':>7} | {'speed-up':>8}"
    )
    print(head)
    print(
        f"{'':12} {'':15} | {'wall':>13} {'':>7} {'(mm)':>7} {'':>5} | {'wall':>17} {'':>7} {'(mm)':>7} | {'(CPU)':>8}"
    )
    print("-" * len(head))
    new_rates, new_cpu, pairs = [], [], []
    for k, gtype in enumerate(GRASP_TYPES):
        for i, obj in enumerate(objects):
            wall, cpu, cands = _cold_call(registry, dbs, task, obj, k, seed, "coarse")
            new_rates.append(len(cands) / wall)
            new_cpu.append(len(cands) / cpu)
            best = cands[0]
            cells = (
                f"{gtype:12} {obj.name:15} | {len(cands) / wall:13.1f} {len(cands) / cpu:7.1f} "
                f"{1e3 * best.info['matching_error_m']:7.3f} {best.matching_error:5.3f} | "
            )
            run_old = old == "all" or (old == "first" and i == 0 and (not quick or k == 0))
            if run_old:
                o_wall, o_cpu, o_cands = _cold_call(registry, dbs, task, obj, k, seed, "exhaustive")
                old_d = {c.info["patch"]: c.info["matching_error_m"] for c in o_cands}
                pairs += [
                    (c.info["matching_error_m"], old_d[c.info["patch"]]) for c in cands if c.info["patch"] in old_d
                ]
                cells += (
                    f"{len(o_cands) / o_wall:17.2f} {len(o_cands) / o_cpu:7.2f} "
                    f"{1e3 * o_cands[0].info['matching_error_m']:7.3f} | {o_cpu / cpu:7.1f}x"
                )
            else:
                cells += f"{'-':>17} {'-':>7} {'-':>7} | {'-':>8}"
            print(cells, flush=True)
    print(
        f"coarse search: {min(new_rates):.1f}-{max(new_rates):.1f} cold candidates/s wall clock (median "
        f"{np.median(new_rates):.1f}), {min(new_cpu):.1f}-{max(new_cpu):.1f} per CPU second (median "
        f"{np.median(new_cpu):.1f}); target >= 5"
    )
    if pairs:
        diff = 1e3 * np.array([a - b for a, b in pairs])
        print(
            f"d of the same patches, coarse - exhaustive ({len(diff)} patches): median {np.median(diff):+.3f} mm, "
            f"90th percentile {np.percentile(diff, 90):+.3f} mm, max {diff.max():+.3f} mm; coarse within 0.25 mm of "
            f"exhaustive or better on {np.mean(diff <= 0.25):.0%}, better on {np.mean(diff < 0):.0%}"
        )


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument(
        "--quick",
        action="store_true",
        help="2 matches per object; in the candidates table one object and, for icp, one grasp type and 2 templates; "
        "in the cold table one object",
    )
    ap.add_argument("--seed", type=int, default=0, help="seed of the patches, transforms, noise and candidates")
    ap.add_argument(
        "--matches", type=int, default=None, help="matches per object and condition (default 10, --quick 2)"
    )
    ap.add_argument("--max-angle", type=float, default=30.0, help="deg, largest rotation of a source")
    ap.add_argument("--max-shift", type=float, default=10.0, help="mm, largest shift of a source")
    ap.add_argument(
        "--density",
        type=float,
        default=DEFAULT_DENSITY,
        help=f"points per m^2 of the object clouds (default {DEFAULT_DENSITY:g}, the contact databases')",
    )
    ap.add_argument("--no-candidates", action="store_true", help="no table of every generator's candidates per second")
    ap.add_argument("--no-cold", action="store_true", help="no table of cold ICP candidates per (type, object)")
    ap.add_argument(
        "--old",
        choices=("all", "first", "none"),
        default=None,
        help="cold table: run the exhaustive search (earlier versions) on every (type, object), on the first object "
        "of each type (--quick: of the first type only), or not at all (default: all; --quick: first)",
    )
    args = ap.parse_args(argv)
    per_object = args.matches or (2 if args.quick else 10)

    from prefgrasp_grasping.task import KNOWN_OBJECTS
    from prefgrasp_scene.objects import default_library

    library = default_library(False)
    objects = [library.get(n) for n in KNOWN_OBJECTS]
    print(
        f"python {platform.python_version()}, numpy {np.__version__}, kiss-icp {metadata.version('kiss-icp')}, "
        f"trimesh {metadata.version('trimesh')}; threads pinned to 1; seed {args.seed}"
    )
    if not (np.isfinite(args.density) and args.density > 0):
        ap.error(f"--density must be a positive number of points per m^2, got {args.density}")
    matches = make_matches(objects, per_object, args.seed, args.max_angle, args.max_shift / 1000.0, args.density)
    print(
        f"\nregistration: {per_object} matches per object and condition ({len(objects)} objects), rotation "
        f"U(0, {args.max_angle:g} deg), shift U(0, {args.max_shift:g} mm), target patch {PATCH_RADIUS * 1e3:g} mm, "
        f"{args.density:g} points/m^2; "
        f"success = rot < {SUCCESS_DEG:g} deg and trans < {SUCCESS_MM:g} mm"
    )
    registration_table(
        matches, {"kiss-icp": Registrar(), "trimesh": TrimeshRegistrar(), "coarse": CoarseThenKiss()}, objects
    )
    if not args.no_candidates:
        print("\ncandidates per second")
        candidates_table(args.quick, args.seed)
    if not args.no_cold:
        print("\ncold ICP candidates per (grasp type, object)")
        cold_icp_table(args.quick, args.seed, args.old or ("first" if args.quick else "all"))
    return 0


if __name__ == "__main__":
    sys.exit(main())
