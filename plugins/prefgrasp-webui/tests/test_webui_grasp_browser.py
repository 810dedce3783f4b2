"""A person judges grasps in a real browser: Debian's headless Chromium (WebGL on SwiftShader), driven by Selenium.

One grasping run on MuJoCo: both 3-D replays draw the hand and the object (the pixels change between frames and
differ from the empty scene), answers go by keyboard, a key pressed right after a question appears is ignored, an
answer is undone (logged, asked again), and after the run stops and is resumed the open tab reconnects by itself.
Skipped, with the install command as the reason, where chromium, chromium-driver or selenium is missing.
"""

import base64
import io
import time

import numpy as np
import pytest

from prefgrasp_core.experiment import resume_experiment, run_experiment
from prefgrasp_core.runs.events import read_events
from prefgrasp_webui.board import OracleClosed
from prefgrasp_webui.browser import chromium_driver, missing_reason
from prefgrasp_webui.client import wait_for_url

pytestmark = [pytest.mark.browser, pytest.mark.skipif(missing_reason() is not None, reason=str(missing_reason()))]


def grasp_config() -> dict:
    """Power grasps of a bottle and a can: 3 random initial rollouts, then 4 learning ones; a question after each."""
    return {
        "name": "webui-grasp-test",
        "seed": 1,
        "rollouts": 4,
        "options": [1],
        "task": {"type": "grasping", "objects": ["bottle", "can"], "include_extras": False},
        "init": {"type": "random", "rollouts": 3},
        "schedule": {"policy_update_every": 5, "model_update_every": 50},
        "active": {"criterion": "always"},
        "evaluation": {"every": 10, "contexts": 2},
        "outcome_model": {"type": "gp-preference", "n_restarts": 0},
        "parameter_model": {"type": "gp-regression", "n_restarts": 0},
        "upper_policy": {"type": "gp-ucb", "samples": 5},
        "oracle": {"type": "web"},
    }


@pytest.fixture
def grasp_registry(prefgrasp_use_registry):
    import prefgrasp_grasping.plugin as grasping_plugin
    import prefgrasp_sim_mujoco.plugin as mujoco_plugin
    import prefgrasp_webui.plugin as webui_plugin

    return prefgrasp_use_registry(grasping_plugin, mujoco_plugin, webui_plugin)


def body(driver, name):
    return driver.find_element("tag name", "body").get_attribute(f"data-{name}")


def pixels(driver, i) -> np.ndarray:
    """The WebGL canvas of panel ``i`` as an (h, w, 3) array (its drawing buffer is preserved)."""
    from PIL import Image

    url = driver.execute_script(f"return document.getElementById('canvas-{i}').toDataURL('image/png')")
    return np.asarray(Image.open(io.BytesIO(base64.b64decode(url.split(",", 1)[1]))).convert("RGB"), dtype=int)


def changed(a, b) -> float:
    """Fraction of pixels that differ between two images."""
    return float(np.mean(np.any(np.abs(a - b) > 8, axis=2)))


def scrub(driver, fraction):
    driver.execute_script(
        "const s = document.getElementById('scrub'); s.value = arguments[0]; s.dispatchEvent(new Event('input'))",
        str(int(1000 * fraction)),
    )


def answers(run_dir):
    return {e["query"]: e for e in read_events(run_dir / "events.jsonl") if e["type"] == "answer"}


def test_a_person_judges_grasps_in_3d(tmp_path, grasp_registry, live_oracles, in_background):
    from selenium.webdriver.common.action_chains import ActionChains
    from selenium.webdriver.support.ui import Select, WebDriverWait

    out = tmp_path / "run"
    run = in_background(lambda: run_experiment(grasp_config(), out=out, progress=False))
    url = wait_for_url(out, timeout_s=300, stop=lambda: run.done)
    driver = chromium_driver(tmp_path / "profile", width=1400, height=860)
    keys = lambda k: ActionChains(driver).send_keys(k).perform()  # noqa: E731
    try:
        wait = WebDriverWait(driver, 120, poll_frequency=0.02)
        driver.get(url)
        wait.until(lambda d: body(d, "question-id") == "0" and body(d, "ready") == "1")
        stats = lambda: driver.execute_script("return PrefGrasp.drawers.grasping.debug.stats()")  # noqa: E731
        wait.until(lambda d: all(s["loaded"] == s["needed"] for s in stats().values()) and len(stats()) == 2)

        # both 3-D views draw the hand and the object: frames differ, and differ from the empty scene
        scrub(driver, 0.0)
        start = [pixels(driver, i) for i in range(2)]
        scrub(driver, 1.0)
        end = [pixels(driver, i) for i in range(2)]
        driver.execute_script("PrefGrasp.drawers.grasping.debug.hideModels(true)")
        scrub(driver, 1.0)
        empty = [pixels(driver, i) for i in range(2)]
        drawn = stats()
        driver.execute_script("PrefGrasp.drawers.grasping.debug.hideModels(false)")
        scrub(driver, 1.0)
        for i in range(2):
            assert changed(start[i], end[i]) > 0.01, f"panel {i}: the replay does not move"
            assert changed(end[i], empty[i]) > 0.02, f"panel {i}: no hand or object drawn"
            assert changed(start[i], empty[i]) > 0.02
            assert drawn[str(i)]["hidden"] and stats()[str(i)]["triangles"] > drawn[str(i)]["triangles"] + 1000
        assert changed(end[0], end[1]) > 0.01  # two different grasps
        captions = [driver.find_element("id", f"caption-{i}").text for i in range(2)]
        assert all("power grasp of the" in c and "mm" in c and "°" in c for c in captions)
        driver.find_element("id", "loop").click()  # loop off
        Select(driver.find_element("id", "speed")).select_by_value("0.25")  # slow motion
        driver.save_screenshot(str(tmp_path / "grasp.png"))

        # answer by keyboard; a second press 100 ms later must not answer the next question, nor a key that comes
        # right as the next question appears, nor one pressed before it appeared that the page handles only 0.5 s
        # after it (a page busy drawing handles keys late). The later presses are made in the page, each at the
        # moment it stands for, because WebDriver's own key presses reach a busy page late: an event keeps the time
        # it was made, as a person's key press keeps the time the keyboard reported.
        driver.execute_script(
            """const ignored = () => Number(document.body.dataset.ignoredKeys || 0);
               let pressedEarly = null;
               document.addEventListener("keydown", (ev) => {
                 if (ev.key !== "1" || pressedEarly) return;
                 pressedEarly = new KeyboardEvent("keydown", {key: "2"});
                 const again = new KeyboardEvent("keydown", {key: "2"});
                 setTimeout(() => document.dispatchEvent(again), 100);
               }, {capture: true});
               new MutationObserver((changes, observer) => {
                 if (document.body.dataset.questionId !== "1") return;
                 observer.disconnect();
                 document.dispatchEvent(new KeyboardEvent("keydown", {key: "2"}));
                 setTimeout(() => {
                   const before = ignored();
                   document.dispatchEvent(pressedEarly);
                   document.body.dataset.earlyKeyIgnored = String(ignored() - before);
                 }, 500);
               }).observe(document.body, {attributes: true, attributeFilter: ["data-question-id"]});"""
        )
        keys("1")
        wait.until(lambda d: body(d, "question-id") == "1")
        latency_ms = int(body(driver, "answer-to-next-ms"))  # the page's own clock: answer sent -> next shown
        assert body(driver, "answered-id") == "0"
        first = answers(out)[0]
        assert first["answer"] == first["shown"][0]  # "1" picks the left side, whichever rollout it shows
        wait.until(lambda d: body(d, "early-key-ignored") is not None)
        assert body(driver, "early-key-ignored") == "1"
        time.sleep(0.3)
        assert 1 not in answers(out) and body(driver, "answered-id") == "0"
        assert "ignored" in driver.find_element("id", "status").text.lower()

        # answer question 1, then undo it: logged as a retraction, its rollouts asked again
        wait.until(lambda d: body(d, "ready") == "1")
        keys("2")
        wait.until(lambda d: body(d, "answered-id") == "1")
        keys("u")
        wait.until(lambda d: body(d, "undone-id") == "1")
        while True:  # answer until the withdrawn question comes back
            wait.until(lambda d: body(d, "state") == "question" and body(d, "ready") == "1")
            qid = int(body(driver, "question-id"))
            meta = driver.find_element("id", "question-meta").text
            if "withdrew your answer to question 1" in meta:
                break
            keys("e")
            wait.until(lambda d, q=qid: body(d, "answered-id") == str(q))
        events = read_events(out / "events.jsonl")
        assert [e["query"] for e in events if e["type"] == "retraction"] == [1]
        q1, again = (
            next(e for e in events if e["type"] == "query" and pred(e))
            for pred in (
                lambda e: e["query"] == 1,
                lambda e: e.get("reask_of") == 1,
            )
        )
        assert (again["first"], again["second"]) == (q1["first"], q1["second"]) and again["query"] == qid
        assert driver.find_element("id", "p-withdrawn").text == "1"

        # the run stops with the question open; the tab goes offline, and reconnects after resume
        for oracle in live_oracles:
            oracle.close()
        with pytest.raises(OracleClosed):
            run.join(60)
        wait.until(lambda d: body(d, "state") == "offline")
        assert driver.find_element("id", "btn-left").get_attribute("disabled") is not None
        resumed = in_background(lambda: resume_experiment(out, progress=False))
        wait.until(lambda d, q=qid: body(d, "question-id") == str(q) and body(d, "state") == "question")
        wait.until(lambda d: body(d, "ready") == "1")
        assert "reconnected" in driver.find_element("id", "status").text.lower()
        keys("1")
        wait.until(lambda d, q=qid: body(d, "answered-id") == str(q))
        assert qid in answers(out)
        assert body(driver, "draw-error") is None and body(driver, "js-error") is None
        for oracle in live_oracles:
            oracle.close()
        with pytest.raises(OracleClosed):
            resumed.join(120)
    finally:
        driver.quit()
    print(f"answer -> next question shown: {latency_ms} ms")
    png = (tmp_path / "grasp.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 20_000
