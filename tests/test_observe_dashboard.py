"""The web dashboard end to end in headless Chromium (Debian's chromium and
chromium-driver, driven by Selenium): the page loads, a live value changes, an alarm is
acknowledged and its state changes, and a screenshot is taken (with
CSTSIM_DOCS_SCREENSHOT=PATH it is also written there, for the docs)."""

from __future__ import annotations

import asyncio
import os
import shutil
import socket
import sqlite3
import threading
import time
from importlib import resources

import pytest

from cstsim.observe.config import load_config
from cstsim.observe.service import Observer

CHROMIUM = shutil.which("chromium")
DRIVER = shutil.which("chromedriver")
INSTALL = (
    "the dashboard test needs headless Chromium from Debian: apt-get install chromium "
    "chromium-driver (.ci/run installs them)"
)


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture
def service(tmp_path):
    data = resources.files("cstsim") / "data" / "logs"
    for suffix in (".csv", ".map.toml"):
        shutil.copy(data / f"site-log-synthetic{suffix}", tmp_path / f"site{suffix}")
    port = free_port()
    cfg = tmp_path / "observer.toml"
    cfg.write_text(
        f"""
[service]
history = "history.db"
batch_interval = "0.2 s"
[dashboard]
listen = "127.0.0.1:{port}"
[alarms]
sump_high = "30 degC"    # the oil is at 40 degC: this alarm is up from the start
[[drive]]
name = "CV-101"
input = "csv"
[drive.csv]
path = "site.csv"
start = "250 s"
speed = 4
[drive.overrides]
"clutch.return_spring_force" = "18.4 kN"
"clutch.friction_offset" = 0.115
"thermal.htc_scale" = 0.9
"""
    )
    obs = Observer(load_config(cfg))
    obs.setup()
    loop = asyncio.new_event_loop()
    stop = asyncio.Event()

    def run():
        asyncio.set_event_loop(loop)
        loop.run_until_complete(obs.run(stop))

    thread = threading.Thread(target=run, daemon=True)
    thread.start()
    yield f"http://127.0.0.1:{port}/", tmp_path
    loop.call_soon_threadsafe(stop.set)
    thread.join(20)
    assert not thread.is_alive(), "the service did not stop"


def browser(tmp_path):
    if not (CHROMIUM and DRIVER):
        pytest.fail(INSTALL)
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    opts = webdriver.ChromeOptions()
    opts.binary_location = CHROMIUM
    for flag in (
        "--headless=new",
        "--no-sandbox",
        "--disable-gpu",
        "--disable-quic",
        "--no-first-run",
        "--disable-background-networking",
        "--disable-component-update",
        "--disable-sync",
        "--window-size=1500,1050",
        f"--user-data-dir={tmp_path / 'chromium-profile'}",
    ):
        opts.add_argument(flag)
    return webdriver.Chrome(service=Service(DRIVER), options=opts)


def wait(what, predicate, timeout=20.0):
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        try:
            value = predicate()
        except Exception:  # the element not there yet
            value = None
        if value:
            return value
        time.sleep(0.1)
    raise AssertionError(f"within {timeout:g} s: {what}")


def test_the_dashboard_shows_live_values_and_acknowledges_an_alarm(service):
    from selenium.webdriver.common.by import By

    url, tmp_path = service
    driver = browser(tmp_path)
    try:
        driver.get(url)
        css = driver.find_element
        first = wait(
            "a temperature shown", lambda: (t := css(By.CSS_SELECTOR, ".temp").text) != "–" and t
        )
        wait("the temperature changes", lambda: css(By.CSS_SELECTOR, ".temp").text != first)
        assert css(By.ID, "link").text == "live"
        row = '#alarms tr[data-alarm="CV-101/sump_high"]'
        wait(
            "the sump alarm new",
            lambda: css(By.CSS_SELECTOR, row).get_attribute("class") == "unack_active",
        )
        css(By.CSS_SELECTOR, f"{row} button.ack").click()  # the row stays while its state does
        wait(
            "the sump alarm acknowledged",
            lambda: css(By.CSS_SELECTOR, row).get_attribute("class") == "ack_active",
        )
        wait("the start under way", lambda: css(By.CSS_SELECTOR, ".state").text == "slipping")
        time.sleep(4.0)  # a few seconds of the start in the trend
        shot = tmp_path / "dashboard.png"
        assert driver.save_screenshot(str(shot)) and shot.stat().st_size > 10_000
        if os.environ.get("CSTSIM_DOCS_SCREENSHOT"):
            shutil.copy(shot, os.environ["CSTSIM_DOCS_SCREENSHOT"])
    finally:
        driver.quit()
    time.sleep(0.5)  # the journal written with the next batch
    with sqlite3.connect(tmp_path / "history.db") as c:
        rows = c.execute(
            "SELECT state, by_user FROM journal WHERE name = 'sump_high' ORDER BY rowid"
        ).fetchall()
    assert ("acknowledged", "operator") in rows
