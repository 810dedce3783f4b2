"""Headless Chromium for the browser tests and the README screenshot: Debian's ``chromium`` and ``chromium-driver``
driven by Selenium (``pip install selenium``). Nothing is downloaded: the browser and driver paths are given, so
Selenium does not look for a driver of its own.
"""

from __future__ import annotations

import importlib.util
import shutil
from pathlib import Path

__all__ = ["CHROMIUM_FLAGS", "find_chromium", "missing_reason", "chromium_driver"]

#: as root Chromium needs --no-sandbox; WebGL (the grasp replays) runs on SwiftShader, Chromium's CPU renderer, which
#: recent versions enable only when asked (--enable-unsafe-swiftshader: fine for a local page of our own); the rest
#: keep a test browser quiet and off the network
CHROMIUM_FLAGS = (
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--use-angle=swiftshader",
    "--enable-unsafe-swiftshader",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--no-first-run",
    "--disable-dev-shm-usage",
)
CHROMEDRIVER = "/usr/bin/chromedriver"


def find_chromium() -> tuple[str, str] | None:
    """(browser, driver) paths of Debian's packages, or None."""
    browser = shutil.which("chromium") or ("/usr/bin/chromium" if Path("/usr/bin/chromium").exists() else None)
    driver = shutil.which("chromedriver") or (CHROMEDRIVER if Path(CHROMEDRIVER).exists() else None)
    return (browser, driver) if browser and driver else None


def missing_reason() -> str | None:
    """Why a browser cannot be driven here (what to install), or None."""
    if find_chromium() is None:
        return "headless Chromium is not installed: apt-get install -y chromium chromium-driver"
    if importlib.util.find_spec("selenium") is None:
        return "selenium is not installed: pip install selenium"
    return None


def chromium_driver(user_data_dir: str | Path, width: int = 1400, height: int = 860):
    """A Selenium WebDriver on headless Chromium with a fresh profile in ``user_data_dir``."""
    reason = missing_reason()
    if reason:
        raise RuntimeError(reason)
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    browser, driver = find_chromium()
    options = webdriver.ChromeOptions()
    options.binary_location = browser
    for flag in CHROMIUM_FLAGS:
        options.add_argument(flag)
    options.add_argument(f"--user-data-dir={user_data_dir}")
    options.add_argument(f"--window-size={width},{height}")
    return webdriver.Chrome(service=Service(executable_path=driver), options=options)
