"""Smoke test of benchmarks/bench_candidates.py --quick: it runs and prints its three tables."""

import re
import subprocess
import sys
from pathlib import Path

import pytest

pytest.importorskip("prefgrasp_grasping")
pytest.importorskip("prefgrasp_sim_mujoco")

SCRIPT = Path(__file__).resolve().parents[3] / "benchmarks" / "bench_candidates.py"


@pytest.fixture(scope="module")
def output():
    if not SCRIPT.exists():
        pytest.skip("the benchmarks folder is not part of this checkout")
    res = subprocess.run(
        [sys.executable, str(SCRIPT), "--quick", "--seed", "1"],
        capture_output=True,
        text=True,
        timeout=600,
        cwd=SCRIPT.parents[1],
    )
    assert res.returncode == 0, res.stderr[-3000:]
    return res.stdout


def _row(output, *words):
    pattern = r"^\s*" + r"\s+".join(map(re.escape, words)) + r"\s+\|(.*)$"
    match = re.search(pattern, output, re.MULTILINE)
    assert match, f"no row {words} in:\n{output}"
    return [cell.split() for cell in match.group(1).split("|")]


def test_registration_table_has_both_engines_and_clean_matches_succeed(output):
    assert "rot med" in output and "ms/match" in output
    for condition in ("clean", "noisy"):
        for engine in ("kiss-icp", "trimesh", "coarse"):
            rot, trans, d, success, ms = _row(output, condition, engine)[:5]
            assert all(float(v) >= 0 for v in rot + trans + d + ms)
            if condition == "clean":  # the source is the target's own points: both engines find the exact pose
                assert success == ["100%"] and float(rot[0]) < 0.1 and float(trans[0]) < 0.1
    assert "success by object" in output


def test_candidates_table_covers_task_and_icp(output):
    assert "candidates per second" in output
    first, _other, repeat = _row(output, "task", "pinch")[:3]
    assert float(first[0]) > 0 and repeat[-1].endswith("/s")
    first, _other, repeat = _row(output, "icp", "pinch")[:3]
    assert float(first[0]) > 0 and float(repeat[-1].rstrip("/s")) > 0


def test_cold_icp_table_has_every_grasp_type_and_the_old_search_on_one(output):
    assert "cold ICP candidates per (grasp type, object)" in output
    for gtype in ("pinch", "power", "medium_wrap"):
        new, old, speed_up = _row(output, gtype, "small_box")[:3]
        rate, cpu_rate, d_mm, d_norm = map(float, new)
        assert rate > 0 and cpu_rate > 0 and d_mm >= 0 and 0 <= d_norm <= 1
        assert d_norm == pytest.approx(d_mm / 8.0, abs=1e-3)  # d / (2 r), r = 4 mm
        if gtype == "pinch":  # --quick runs the exhaustive search on the first type only
            assert float(old[0]) > 0 and speed_up[0].endswith("x")
        else:
            assert old == ["-", "-", "-"]
    assert re.search(r"^coarse search: .* cold candidates/s wall clock", output, re.MULTILINE)
    assert re.search(r"^d of the same patches, coarse - exhaustive \(5 patches\)", output, re.MULTILINE)
