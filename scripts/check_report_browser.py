#!/usr/bin/env python3
"""Open a dataset's report (DIR/report/index.html) in headless Chromium and check it as a reader
would see it: every image loaded (none broken: each <img> complete with a natural width, read
from the page's DOM), and the page's text holds the section titles and table headers given.

usage: check_report_browser.py DIR SCREENSHOT.png [--expect TEXT ...]

Needs Debian's chromium and chromium-driver (/usr/bin/chromium, /usr/bin/chromedriver; the
test script installs them when it runs as root) and selenium from PyPI. Exits 0 and prints
"ok N images" when the page passes, 1 with the reasons otherwise, 2 when the browser or
selenium is missing (the caller skips).
"""
import argparse
import json
import os
import pathlib
import shutil
import sys
import tempfile

CHROMIUM = os.environ.get("DEXFARM_CHROMIUM", "/usr/bin/chromium")
DRIVER = os.environ.get("DEXFARM_CHROMEDRIVER", "/usr/bin/chromedriver")


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("dir")
    ap.add_argument("screenshot")
    ap.add_argument("--expect", nargs="*", default=[])
    ap.add_argument("--width", type=int, default=1280)
    ap.add_argument("--height", type=int, default=2400)
    a = ap.parse_args()
    page = pathlib.Path(a.dir, "report", "index.html").resolve()
    if not page.is_file():
        print(f"{page}: no report page", file=sys.stderr)
        return 1
    if not (shutil.which(CHROMIUM) and shutil.which(DRIVER)):
        print(f"SKIP: no {CHROMIUM} / {DRIVER} (apt-get install chromium chromium-driver)")
        return 2
    try:
        from selenium import webdriver
        from selenium.webdriver.chrome.service import Service
    except ImportError:
        print("SKIP: selenium is not installed (pip install selenium)")
        return 2
    profile = tempfile.mkdtemp(prefix="dexfarm-chromium-")
    opts = webdriver.ChromeOptions()
    opts.binary_location = CHROMIUM
    # the flags this machine's closed network needs (no background connections), as root
    for f in ["--headless=new", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
              "--disable-background-networking", "--disable-component-update", "--disable-sync",
              "--disable-dev-shm-usage", f"--user-data-dir={profile}", f"--window-size={a.width},{a.height}"]:
        opts.add_argument(f)
    driver = webdriver.Chrome(service=Service(executable_path=DRIVER), options=opts)
    try:
        driver.set_page_load_timeout(60)
        driver.get(page.as_uri())
        # wait until every image has finished (loaded or failed)
        driver.execute_async_script(
            "const done = arguments[arguments.length - 1];"
            "Promise.all([...document.images].map(i => i.complete ? 0 :"
            " new Promise(r => { i.onload = r; i.onerror = r; }))).then(() => done(0));")
        images = driver.execute_script(
            "return [...document.images].map(i => ({src: i.getAttribute('src'), ok: i.complete && i.naturalWidth > 0,"
            " w: i.naturalWidth, h: i.naturalHeight}));")
        text = driver.execute_script("return document.body.innerText;")
        headers = driver.execute_script("return [...document.querySelectorAll('th, h1, h2')].map(e => e.innerText.trim());")
        driver.save_screenshot(a.screenshot)
    finally:
        driver.quit()
        shutil.rmtree(profile, ignore_errors=True)
    bad = [i["src"] for i in images if not i["ok"]]
    missing = [e for e in a.expect if e not in text]
    problems = []
    if not images:
        problems.append("the page has no images")
    if bad:
        problems.append(f"{len(bad)} of {len(images)} images did not load: {bad}")
    if missing:
        problems.append(f"the page's text lacks {missing}")
    if problems:
        print("; ".join(problems), file=sys.stderr)
        print(json.dumps({"headers": headers}), file=sys.stderr)
        return 1
    print(f"ok {len(images)} images, {len(headers)} titles and headers")
    return 0


if __name__ == "__main__":
    sys.exit(main())
