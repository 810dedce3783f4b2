"""Screenshot of the web oracle for the README (``docs/webui.png``; with ``--k 3`` a best-of-3 question,
``docs/webui_best_of_3.png``; with ``--task grasping`` the 3-D grasp replays, ``docs/webui_grasp.png``).

A short run with ``oracle = {type = "web"}`` is answered by a scripted person through the HTTP API (ball throwing:
the throw that lands closer for less energy wins; grasping: the grasp that lifts the object higher); after ``--at``
questions the page is opened in headless Chromium and photographed once both replays have ended (grasps: paused
half-way up the lift). Needs Debian's ``chromium`` and ``chromium-driver`` and ``pip install selenium``; nothing
is downloaded.

    python examples/webui_screenshot.py [--out docs/webui.png] [--at 30] [--k 3] [--task grasping]
"""

from __future__ import annotations

import argparse
import tempfile
import threading
import time
from pathlib import Path

CONFIG = {
    "name": "webui-screenshot",
    "seed": 2,
    "rollouts": 40,
    "task": {"type": "ballthrow"},
    "init": {"type": "random", "rollouts": 6},
    "schedule": {"policy_update_every": 5, "model_update_every": 20},
    "active": {"criterion": "always"},
    "evaluation": {"every": 4, "contexts": 8},
    "outcome_model": {"type": "gp-preference", "n_restarts": 0},
    "parameter_model": {"type": "gp-regression", "n_restarts": 0},
    "upper_policy": {"type": "gp-ucb", "samples": 10},
    "oracle": {"type": "web", "port": 0},
}


GRASP_CONFIG = {
    "name": "webui-screenshot-grasp",
    "seed": 4,
    "rollouts": 12,
    "task": {"type": "grasping", "include_extras": False},
    "init": {"type": "demonstrations"},
    "schedule": {"policy_update_every": 4, "model_update_every": 50},
    "active": {"criterion": "always"},
    "evaluation": {"every": 20, "contexts": 4},
    "outcome_model": {"type": "gp-preference", "n_restarts": 0},
    "parameter_model": {"type": "gp-regression", "n_restarts": 0},
    "upper_policy": {"type": "gp-ucb", "samples": 5},
    "oracle": {"type": "web", "port": 0},
}


def prefer(question: dict):
    """The scripted person: Eq. 4.5 without noise, read off the drawn frames; the answer is the best side's role."""
    cost = [s["frames"]["distance"] + s["frames"]["speed"] ** 2 / 16 for s in question["sides"]]
    return question["sides"][min(range(len(cost)), key=cost.__getitem__)]["role"]


def prefer_grasp(question: dict):
    """The scripted person for grasps: the one whose object ends highest above where it stood."""
    rise = [s["frames"]["poses"][-1][-1][2] - s["frames"]["poses"][0][-1][2] for s in question["sides"]]
    return question["sides"][max(range(len(rise)), key=rise.__getitem__)]["role"]


def use_plugins_from_checkout() -> None:
    """Without `pip install`, register the ball-throwing and web plugins in-process."""
    from prefgrasp_core import plugins
    from prefgrasp_core.testing.registries import isolated_registry

    registry = plugins.get_registry()
    if "web" in registry["oracles"] and "grasping" in registry["tasks"]:
        return
    import prefgrasp_ballthrow.plugin as ballthrow_plugin
    import prefgrasp_grasping.plugin as grasping_plugin
    import prefgrasp_sim_mujoco.plugin as mujoco_plugin
    import prefgrasp_webui.plugin as webui_plugin

    plugins._CACHE["registry"] = isolated_registry([ballthrow_plugin, grasping_plugin, mujoco_plugin, webui_plugin])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=None, help="default: docs/webui.png, or webui_best_of_K.png")
    parser.add_argument("--at", type=int, default=30, help="photograph question number AT")
    parser.add_argument("--k", type=int, default=2, help="rollouts per question (k > 2: best-of-k questions)")
    parser.add_argument("--task", choices=("ballthrow", "grasping"), default="ballthrow")
    args = parser.parse_args()
    docs = Path(__file__).resolve().parent.parent / "docs"
    grasping = args.task == "grasping"
    if args.out is None:
        args.out = docs / (
            "webui_grasp.png" if grasping else "webui.png" if args.k == 2 else f"webui_best_of_{args.k}.png"
        )
    config = GRASP_CONFIG if grasping else CONFIG
    if args.k != 2:
        config = dict(config, query={"type": "best-of-k", "k": args.k})
    choose = prefer_grasp if grasping else prefer

    from prefgrasp_core.experiment import run_experiment
    from prefgrasp_webui.browser import chromium_driver
    from prefgrasp_webui.client import WebOracleClient

    use_plugins_from_checkout()
    with tempfile.TemporaryDirectory() as tmp:
        run_dir = Path(tmp) / "run"
        errors: list[BaseException] = []

        def run():
            try:
                run_experiment(config, out=run_dir, progress=False)
            except BaseException as exc:  # reported below
                errors.append(exc)

        thread = threading.Thread(target=run, daemon=True)
        thread.start()
        client = WebOracleClient.from_run_dir(run_dir, stop=lambda: not thread.is_alive())
        driver, last, shot = None, None, False
        try:
            while thread.is_alive():
                status, data = client.question(after=last, wait_s=0.5)
                if status != 200 or data["status"] == "closed":
                    break
                if data["status"] != "question" or data["question"]["id"] == last:
                    continue
                q = data["question"]
                if q["id"] >= args.at and not shot:
                    driver = chromium_driver(Path(tmp) / "profile", width=1400, height=820)
                    driver.get(client.base + f"/?token={client.token}")
                    body = lambda driver=driver: driver.find_element("tag name", "body")  # noqa: E731
                    deadline = time.monotonic() + 60
                    driver.find_element("id", "loop").click()  # loop off: the replays stop at their end
                    while time.monotonic() < deadline and not (
                        body().get_attribute("data-question-id") == str(q["id"])
                        and body().get_attribute("data-playing") == "0"
                    ):
                        time.sleep(0.05)
                    if grasping:  # half-way up the lift: the hands hold the objects in the air
                        driver.execute_script(
                            "const s = document.getElementById('scrub'); s.value = 880;"
                            "s.dispatchEvent(new Event('input'))"
                        )
                        time.sleep(0.5)
                    args.out.parent.mkdir(parents=True, exist_ok=True)
                    driver.save_screenshot(str(args.out))
                    shot = True
                    print(f"wrote {args.out} (question {q['id']})")
                time.sleep(float(data.get("min_view_s") or 0.0))
                client.answer(q["id"], choose(q))
                last = q["id"]
        finally:
            if driver is not None:
                driver.quit()
        thread.join(120)
        if errors:
            raise errors[0]
        if not shot:
            raise SystemExit(f"the run asked fewer than {args.at} questions; lower --at")


if __name__ == "__main__":
    main()
