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
