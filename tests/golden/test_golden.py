"""Behaviour is preserved: shortened reference runs reproduce their recorded events and summary bit for bit."""

import pytest

import golden_check

pytest.importorskip("prefgrasp_ballthrow")


@pytest.mark.parametrize("case", sorted(golden_check.CASES))
def test_reference_run_is_reproduced_bit_for_bit(case, tmp_path):
    same, why = golden_check.same_machine()
    if not same:
        pytest.skip(f"golden records are bit-exact only on the machine kind that made them: {why}")
    if case.startswith("grasp"):
        pytest.importorskip("prefgrasp_grasping")
        pytest.importorskip("prefgrasp_sim_mujoco")
    record = golden_check.run_case(case, tmp_path)
    diff = golden_check.compare(case, record)
    assert diff is None, diff


def test_records_of_this_machine_kind_are_chosen(tmp_path, monkeypatch):
    """Equal fingerprints first; else a record made before a field was fingerprinted, agreeing on all it has; else
    none (the reference-run test then skips)."""
    import json

    here = {"cpu": "EPYC", "blas": ["openblas"], "simd": ["AVX512"]}
    monkeypatch.setattr(golden_check, "fingerprint", lambda: dict(here))
    monkeypatch.setattr(golden_check, "RECORDS", tmp_path)
    for kind, fp in {"old": {"cpu": "EPYC", "blas": ["openblas"]}, "other": {**here, "simd": ["AVX2"]}}.items():
        (tmp_path / kind).mkdir()
        (tmp_path / kind / "machine.json").write_text(json.dumps(fp))
    assert golden_check.records_dir() == tmp_path / "old"  # no equal fingerprint: the older record agrees
    (tmp_path / "exact").mkdir()
    (tmp_path / "exact" / "machine.json").write_text(json.dumps(here))
    assert golden_check.records_dir() == tmp_path / "exact"
    here["cpu"] = "Xeon"
    assert golden_check.records_dir() is None and not golden_check.same_machine()[0]
