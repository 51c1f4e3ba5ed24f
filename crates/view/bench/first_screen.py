"""How fast the viewer's first screen is in headless Chromium, and the server's memory.

usage: python first_screen.py URL [PID] [--repeat N] [--screenshot FILE]

Loads URL (a running `cargo xtask view OUT`) N times in a fresh headless Chromium
(Debian's chromium and chromedriver, selenium) and prints, per load, the milliseconds from
navigation start until the grid's first cards are in the page (`ready`) and until their
thumbnails are decoded (`images`); then the same after a jump to the middle of the grid
(a page far from the first); and, given the server's PID, its resident memory (VmRSS, peak
VmHWM) from /proc. Needs CAFM_CHROMIUM / CAFM_CHROMEDRIVER or both on PATH."""

import os
import shutil
import sys
import tempfile
import time

from selenium import webdriver
from selenium.webdriver.chrome.service import Service

FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
         "--disable-background-networking", "--disable-component-update", "--disable-sync",
         "--window-size=1280,900"]

# Resolves with the time at which every image of the page has loaded (or failed).
IMAGES = ("const done = arguments[0];"
          "const poll = () => [...document.images].every((i) => i.complete)"
          " ? done(performance.now()) : setTimeout(poll, 5);"
          "poll();")


def memory(pid):
    fields = {}
    with open(f"/proc/{pid}/status") as f:
        for line in f:
            k, _, v = line.partition(":")
            if k in ("VmRSS", "VmHWM"):
                fields[k] = v.strip()
    return fields


def wait_ready(driver):
    end = time.time() + 60
    while time.time() < end:
        if driver.execute_script("return document.body && document.body.dataset.ready"):
            return driver.execute_script("return performance.now()")
        time.sleep(0.005)
    raise SystemExit("the page never became ready")


def main():
    args = sys.argv[1:]
    repeat, shot = 5, None
    if "--repeat" in args:
        i = args.index("--repeat"); repeat = int(args[i + 1]); del args[i:i + 2]
    if "--screenshot" in args:
        i = args.index("--screenshot"); shot = args[i + 1]; del args[i:i + 2]
    url, pid = args[0], (args[1] if len(args) > 1 else None)
    profile = tempfile.mkdtemp(prefix="cafm-bench-")
    opts = webdriver.ChromeOptions()
    opts.binary_location = os.environ.get("CAFM_CHROMIUM") or shutil.which("chromium")
    for f in FLAGS + [f"--user-data-dir={profile}"]:
        opts.add_argument(f)
    driver = webdriver.Chrome(
        service=Service(os.environ.get("CAFM_CHROMEDRIVER") or shutil.which("chromedriver")),
        options=opts)
    try:
        for k in range(repeat):
            # A fresh load each time: cache off, so thumbnails come from the server.
            driver.execute_cdp_cmd("Network.setCacheDisabled", {"cacheDisabled": True})
            driver.get(url)
            ready = wait_ready(driver)
            images = driver.execute_async_script(IMAGES)
            cards = driver.execute_script("return document.querySelectorAll('.card').length")
            total = driver.execute_script("return document.getElementById('count').textContent")
            print(f"load {k + 1}: ready {ready:.0f} ms, images {images:.0f} ms ({cards} cards of {total})")
        t0 = driver.execute_script("return performance.now()")
        driver.execute_script("const s = document.getElementById('scroller'); s.scrollTop = s.scrollHeight / 2;")
        end = time.time() + 60
        while time.time() < end:
            n = driver.execute_script(
                "const s = document.getElementById('scroller');"
                "return [...document.querySelectorAll('.card')].filter((c) => c.offsetTop >= s.scrollTop - 300).length")
            if n:
                break
            time.sleep(0.005)
        t1 = driver.execute_async_script(IMAGES)
        print(f"jump to the middle: cards and images in {t1 - t0:.0f} ms")
        if shot:
            driver.execute_script("document.getElementById('scroller').scrollTop = 0")
            time.sleep(0.5)
            driver.save_screenshot(shot)
    finally:
        driver.quit()
        shutil.rmtree(profile, ignore_errors=True)
    if pid:
        print(f"server memory: {memory(pid)}")


if __name__ == "__main__":
    main()
