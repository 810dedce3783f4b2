"""A small kill -9 campaign (``benchmarks/kill_campaign.py``): runs killed at random and at injected points, a
resume killed too, a web-oracle run killed with a question open — each resumed identically."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


@pytest.mark.slow
def test_a_small_kill_campaign_resumes_every_run_identically(tmp_path):
    pytest.importorskip("prefgrasp_ballthrow")
    pytest.importorskip("prefgrasp_webui")
    done = subprocess.run(
        [
            sys.executable,
            str(ROOT / "benchmarks" / "kill_campaign.py"),
            "--ball",
            "2",
            "--grasp",
            "0",
            "--human",
            "1",
            "--workdir",
            str(tmp_path),
        ],
        capture_output=True,
        text=True,
        timeout=900,
        check=False,
    )
    assert done.returncode == 0, done.stdout + done.stderr
    killed, identical = re.fullmatch(
        r"(\d+) killed, (\d+) resumed identically", done.stdout.strip().splitlines()[-1]
    ).groups()
    assert killed == identical and int(killed) >= 2, done.stdout  # a random kill may come after a run ended
