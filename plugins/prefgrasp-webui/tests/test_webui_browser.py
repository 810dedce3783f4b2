"""A person in a real browser: Debian's headless Chromium, driven by Selenium, answers a ball-throwing run.

Skipped, with the install command as the reason, where chromium, chromium-driver or selenium is missing.
"""

import pytest

from prefgrasp_core.experiment import run_experiment
from prefgrasp_core.runs.events import read_events
from prefgrasp_webui.browser import chromium_driver, missing_reason
from prefgrasp_webui.client import wait_for_url

pytestmark = [pytest.mark.browser, pytest.mark.skipif(missing_reason() is not None, reason=str(missing_reason()))]

# (how, what, the answer it must log): both buttons, arrow and number keys, equal and skip
ACTIONS = [
    ("click", "btn-left", "first"),
    ("click", "btn-right", "second"),
    ("key", "ArrowLeft", "first"),
    ("key", "2", "second"),
    ("key", "e", "equal"),
    ("click", "btn-skip", "skip"),
]


def body(driver, name):
    return driver.find_element("tag name", "body").get_attribute(f"data-{name}")


def test_a_person_answers_by_click_and_key(tmp_path, webui_registry, live_oracles, make_config, in_background):
    from selenium.webdriver.common.action_chains import ActionChains
    from selenium.webdriver.common.keys import Keys
    from selenium.webdriver.support.ui import WebDriverWait

    keys = {"ArrowLeft": Keys.ARROW_LEFT, "2": "2", "e": "e", "r": "r"}
    out = tmp_path / "run"
    cfg = make_config(rollouts=3, shuffle_sides=False)  # left is Query.first: the expected answers below
    run = in_background(lambda: run_experiment(cfg, out=out, progress=False))  # 6 questions
    url = wait_for_url(out, stop=lambda: run.done)
    driver = chromium_driver(tmp_path / "profile")
    try:
        wait = WebDriverWait(driver, 30, poll_frequency=0.05)
        driver.get(url)
        for i, (how, what, expected) in enumerate(ACTIONS):
            wait.until(lambda d, i=i: body(d, "question-id") == str(i) and body(d, "ready") == "1")
            if i == 1:
                driver.find_element("id", "loop").click()  # loop off: the replay stops at its end
                wait.until(lambda d: body(d, "playing") == "0")  # the animation has run to its end
                driver.save_screenshot(str(tmp_path / "question.png"))
                ActionChains(driver).send_keys(keys["r"]).perform()
                assert body(driver, "playing") == "1"  # replay restarted it
                assert driver.find_element("id", "p-questions").text == "2 (2 initial, 0 while learning)"
                assert driver.find_element("id", "p-rollouts").text == "3 of 4 initial + 0 of 3 learning"
                caption = driver.find_element("id", "caption-0").text
                assert "arm" in caption and "goal at x" in caption
            if how == "click":
                driver.find_element("id", what).click()
            else:
                ActionChains(driver).send_keys(keys[what]).perform()
            wait.until(lambda d, i=i: body(d, "answered-id") == str(i))
            assert body(driver, "last-answer") == expected
        assert body(driver, "draw-error") is None and body(driver, "js-error") is None
        run.join(60)
    finally:
        driver.quit()

    events = read_events(out / "events.jsonl")
    answers = [(e["query"], e["answer"]) for e in events if e["type"] == "answer"]
    assert answers == [(i, expected) for i, (_, _, expected) in enumerate(ACTIONS)]
    png = (tmp_path / "question.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 10_000


# best of 3: number keys, a panel's button, equal and skip (the first question has only two stored rollouts)
BEST_OF_3 = [
    ("key", "2", "second"),
    ("key", "3", 2),
    ("key", "1", 0),
    ("click", "btn-choose-1", 1),
    ("key", "e", "equal"),
    ("key", "s", "skip"),
]


def test_a_person_picks_the_best_of_3(tmp_path, webui_registry, live_oracles, make_config, in_background):
    from selenium.webdriver.common.action_chains import ActionChains
    from selenium.webdriver.support.ui import WebDriverWait

    out = tmp_path / "run"
    cfg = dict(make_config(rollouts=3, shuffle_sides=False), query={"type": "best-of-k", "k": 3})
    run = in_background(lambda: run_experiment(cfg, out=out, progress=False))  # 6 questions
    url = wait_for_url(out, stop=lambda: run.done)
    driver = chromium_driver(tmp_path / "profile")
    try:
        wait = WebDriverWait(driver, 30, poll_frequency=0.05)
        driver.get(url)
        for i, (how, what, expected) in enumerate(BEST_OF_3):
            wait.until(lambda d, i=i: body(d, "question-id") == str(i) and body(d, "ready") == "1")
            panels = driver.find_elements("css selector", ".compare .side")
            assert len(panels) == (2 if i == 0 else 3)
            if i == 2:
                driver.find_element("id", "loop").click()
                wait.until(lambda d: body(d, "playing") == "0")
                driver.save_screenshot(str(tmp_path / "best_of_3.png"))
                ActionChains(driver).send_keys("4").perform()  # no fourth panel: nothing happens
                assert body(driver, "state") == "question"
                captions = [driver.find_element("id", f"caption-{j}").text for j in range(3)]
                assert all("goal at x" in c for c in captions)
            if how == "click":
                driver.find_element("id", what).click()
            else:
                ActionChains(driver).send_keys(what).perform()
            wait.until(lambda d, i=i: body(d, "answered-id") == str(i))
            assert body(driver, "last-answer") == str(expected)
        assert body(driver, "draw-error") is None and body(driver, "js-error") is None
        run.join(60)
    finally:
        driver.quit()

    events = read_events(out / "events.jsonl")
    assert [(e["query"], e["answer"]) for e in events if e["type"] == "answer"] == [
        (i, expected) for i, (_, _, expected) in enumerate(BEST_OF_3)
    ]
    assert [len(e.get("items", [0, 0])) for e in events if e["type"] == "query"] == [2, 3, 3, 3, 3, 3]
    png = (tmp_path / "best_of_3.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 10_000
