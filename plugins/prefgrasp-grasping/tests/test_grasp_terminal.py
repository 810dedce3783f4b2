"""The terminal oracle on grasps: the context and each rollout in words with units, and a picture drawn off-screen
on the CPU (MuJoCo's OSMesa renderer in a child process)."""

import ctypes.util
import io

import numpy as np
import pytest
from matplotlib import image

from prefgrasp_core.components.terminal_oracle import TerminalOracle
from prefgrasp_core.interfaces import Query
from prefgrasp_grasping.picture import VIEW_SIZE


def two_demos(task):
    out = []
    for i, (k, j) in enumerate(((1, 0), (1, 7))):
        context, local, omega = task.demonstrations(k)[j]
        out.append(task.execute(i, context, local, k, omega, phase="init"))
    return out


def test_a_grasp_question_in_words_with_units(task, tmp_path):
    first, second = two_demos(task)
    shown = io.StringIO()
    oracle = TerminalOracle(task, run_dir=tmp_path, stdout=shown, read_key=lambda: "2")
    oracle.config = oracle.config.model_copy(update={"pictures": False})
    assert oracle.ask(Query(id=0, first=first, second=second)) == "second"
    text = shown.getvalue()
    assert "horizontal_displacement (m)" in text and "orientation_change (rad)" in text
    assert f"the {first.context.key.replace('_', ' ')} at x 0.00 m, y 0.00 m, turned 0°" in text
    assert "lifted and held" in text and " mm" in text and "°" in text
    assert "picture:" not in text


@pytest.mark.skipif(
    ctypes.util.find_library("OSMesa") is None, reason="libOSMesa not installed (apt-get install libosmesa6)"
)
def test_each_rollout_has_a_picture_drawn_on_the_cpu(task, tmp_path):
    first, second = two_demos(task)
    shown = io.StringIO()
    oracle = TerminalOracle(task, run_dir=tmp_path, stdout=shown, read_key=lambda: "1")
    assert oracle.ask(Query(id=0, first=first, second=second)) == "first"
    for r in (first, second):
        path = tmp_path / "pictures" / f"rollout-{r.index}.png"
        assert f"picture: {path}" in shown.getvalue()
        img = image.imread(path)
        assert img.shape[:2] == (VIEW_SIZE[1], 3 * VIEW_SIZE[0]) and np.std(img[..., :3]) > 0.05
    thirds = np.split(image.imread(tmp_path / "pictures" / "rollout-0.png")[..., :3], 3, axis=1)
    assert np.abs(thirds[0] - thirds[2]).mean() > 0.005  # closed on the object, then held up: the views differ
