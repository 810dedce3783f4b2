"""The grasping task's 3-D renderer for the web UI: compact recorded frames, re-simulated frames, GLB meshes."""

import io
import json

import numpy as np
import pytest
import trimesh

from prefgrasp_core.errors import InvalidData
from prefgrasp_core.interfaces import Rollout
from prefgrasp_grasping.webui import GraspRenderer, grasp_summary
from prefgrasp_scene.hand import PALM_HALF
from prefgrasp_scene.replay import REPLAY_HZ, compact_frames


def demo(task, k=1, i=0, index=0):
    context, local, omega = task.demonstrations(k)[i]
    return task.execute(index, context, local, k, omega, phase="init")


@pytest.fixture
def recording(task, monkeypatch):
    monkeypatch.setattr(task, "record_frames", False)  # restored after the test (the task is shared)
    renderer = GraspRenderer()
    renderer.prepare(task)
    assert task.record_frames
    return renderer


def test_rollouts_keep_compact_frames_once_a_viewer_asks(task, recording):
    r = demo(task)
    f = r.frames
    t = np.asarray(f["times"])
    assert f["bodies"] == [*task.hand.link_names, "object"]
    assert np.asarray(f["poses"]).dtype == np.float32 and f["poses"].shape == (t.size, len(f["bodies"]), 7)
    assert np.all(np.diff(t)[:-1] >= 1 / REPLAY_HZ - 1e-5)  # the last one (the end of the hold) is always kept
    assert t[-1] == pytest.approx(task.timings.duration, abs=1e-6)
    assert t.size <= REPLAY_HZ * task.timings.duration + 2
    assert f["poses"].nbytes < 40_000
    np.testing.assert_allclose(f["poses"][-1, -1, 2], r.outcome[1] + f["poses"][0, -1, 2], atol=2e-3)  # rose o2
    plain = task.execute(0, r.context, r.local, r.option, r.omega, phase="init", record=False)
    np.testing.assert_array_equal(plain.outcome, r.outcome)  # recording changes nothing


def test_a_rollout_without_frames_is_simulated_again_to_the_same_motion(task, recording):
    r = demo(task, k=0, i=2)
    bare = Rollout(index=r.index, option=r.option, context=r.context, local=r.local, omega=r.omega, outcome=r.outcome)
    again = recording.rollout(task, bare)
    own = recording.rollout(task, r)
    np.testing.assert_allclose(again["poses"], own["poses"], atol=1e-5)
    assert again["duration"] == pytest.approx(own["duration"])
    assert again["lift_target_z"] == pytest.approx(own["object_start"][2] + task.timings.lift_height)
    json.dumps({k: np.asarray(v).tolist() if isinstance(v, np.ndarray) else v for k, v in own.items()})


def test_a_rollout_that_was_not_simulated_is_one_still_frame(task, recording):
    r = demo(task)
    skipped = Rollout.without_outcome(r.index, r.option, r.context, r.local, r.omega, 3, "init", "start inside")
    f = recording.rollout(task, skipped)
    assert np.asarray(f["poses"]).shape == (1, len(task.hand.link_names) + 1, 7) and f["duration"] == 0.0
    np.testing.assert_allclose(f["poses"][0, 0, :3], r.omega[0:3], atol=1e-9)  # the palm at the pre-grasp position
    assert "not executed" in grasp_summary(task, skipped)[1]


def test_meshes_are_glb_in_each_bodys_frame(task):
    renderer = GraspRenderer()
    data, ctype = renderer.asset(task, "link-palm")
    assert ctype == "model/gltf-binary" and data[:4] == b"glTF"
    palm = trimesh.load(io.BytesIO(data), file_type="glb", force="mesh")
    np.testing.assert_allclose(palm.bounds, [np.negative(PALM_HALF), PALM_HALF], atol=1e-6)
    bottle = task.library.get("bottle")
    mesh = trimesh.load(io.BytesIO(renderer.asset(task, "object-bottle")[0]), file_type="glb", force="mesh")
    np.testing.assert_allclose(mesh.bounds, bottle.bounds, atol=1e-4)
    assert renderer.asset(task, "table")[0][:4] == b"glTF"
    for bad in ("link-nope", "object-nope", "../../etc/passwd", "object-", "tables"):
        assert renderer.asset(task, bad) is None


def test_the_summary_has_units_and_words(task):
    lines = grasp_summary(task, demo(task))
    assert lines[0].startswith("power grasp of the") and "mm" in lines[1] and "°" in lines[2]


def test_compact_frames_refuses_malformed_records():
    good = {"times": np.arange(5) * 0.02, "bodies": ["a", "object"], "poses": np.zeros((5, 2, 7))}
    assert compact_frames(good)["times"].tolist() == pytest.approx([0.0, 0.04, 0.08])
    for bad in (None, {"times": [0.0]}, dict(good, poses=np.zeros((4, 2, 7))), dict(good, times=[np.nan] * 5)):
        with pytest.raises(InvalidData):
            compact_frames(bad)


def test_the_plugin_registers_the_renderer_without_importing_it():
    import prefgrasp_grasping.plugin as plugin

    found = []
    plugin.prefgrasp_webui_register_renderers(register=lambda name, factory: found.append((name, factory)))
    assert found == [("grasping", "prefgrasp_grasping.webui:GraspRenderer")]
