"""Screenshot of the web oracle for the README (``docs/webui.png``; with ``--k 3`` a best-of-3 question,
``docs/webui_best_of_3.png``).

A short ball-throwing run with ``oracle = {type = "web"}`` is answered by a scripted person through the HTTP API
(the throw that lands closer for less energy wins); after ``--at`` questions the page is opened in headless Chromium
and photographed once both animations have ended. Needs Debian's ``chromium`` and ``chromium-driver`` and
``pip install selenium``; nothing is downloaded.

    python examples/webui_screenshot.py [--out docs/webui.png] [--at 30] [--k 3]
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


def prefer(question: dict):
    """The scripted person: Eq. 4.5 without noise, read off the drawn frames; the answer is the best side's role."""
    cost = [s["frames"]["distance"] + s["frames"]["speed"] ** 2 / 16 for s in question["sides"]]
    return question["sides"][min(range(len(cost)), key=cost.__getitem__)]["role"]


def use_plugins_from_checkout() -> None:
    """Without `pip install`, register the ball-throwing and web plugins in-process."""
    from prefgrasp_core import plugins
    from prefgrasp_core.testing.registries import isolated_registry

    if "web" in plugins.get_registry()["oracles"]:
        return
    import prefgrasp_ballthrow.plugin as ballthrow_plugin
    import prefgrasp_webui.plugin as webui_plugin

    plugins._CACHE["registry"] = isolated_registry([ballthrow_plugin, webui_plugin])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=None, help="default: docs/webui.png, or webui_best_of_K.png")
    parser.add_argument("--at", type=int, default=30, help="photograph question number AT")
    parser.add_argument("--k", type=int, default=2, help="rollouts per question (k > 2: best-of-k questions)")
    args = parser.parse_args()
    docs = Path(__file__).resolve().parent.parent / "docs"
    if args.out is None:
        args.out = docs / ("webui.png" if args.k == 2 else f"webui_best_of_{args.k}.png")
    config = dict(CONFIG, query={"type": "best-of-k", "k": args.k}) if args.k != 2 else CONFIG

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
                    deadline = time.monotonic() + 30
                    while time.monotonic() < deadline and not (
                        body().get_attribute("data-question-id") == str(q["id"])
                        and body().get_attribute("data-playing") == "0"
                    ):
                        time.sleep(0.05)
                    args.out.parent.mkdir(parents=True, exist_ok=True)
                    driver.save_screenshot(str(args.out))
                    shot = True
                    print(f"wrote {args.out} (question {q['id']})")
                client.answer(q["id"], prefer(q))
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
