"""Headless Chromium for the tests of saved pages (Meshcat scenes, commissioning)."""

import os
import re
import shutil
import subprocess

import pytest

CHROMIUM = shutil.which("chromium")
# .ci/run installs Debian's chromium (CI must have it); elsewhere the browser tests skip
# and say what is missing.
needs_chromium = pytest.mark.skipif(
    CHROMIUM is None and not os.environ.get("CI"),
    reason="needs Debian's chromium (apt-get install chromium), as .ci/run installs it")

FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--no-first-run",
         "--disable-background-networking", "--disable-component-update", "--disable-sync"]

# Two cameras over the one-arm cell (tests/cells.py), for the pages under test.
LAYOUT = ("cameras:\n"
          "  - {name: north_cam, position: [1.2, 2.3, 2.0], yaw_deg: -90, pitch_deg: 40}\n"
          "  - {name: west_cam, position: [-0.4, 0.8, 2.0], yaw_deg: 10, pitch_deg: 35}\n")


def chromium(url, tmp_path, *args):
    profile = tmp_path / f"profile{len(list(tmp_path.glob('profile*')))}"
    return subprocess.run([CHROMIUM or "chromium", *FLAGS, f"--user-data-dir={profile}",
                           "--virtual-time-budget=6000", *args, url],
                          capture_output=True, text=True, timeout=180)


def scene_tree(url, tmp_path):
    """The names in meshcat's scene tree panel once the page has loaded."""
    dom = chromium(url, tmp_path, "--dump-dom").stdout
    return set(re.findall(r'<li class="title">([^<]+)</li>', dom))
