"""Headless Chromium (Debian's chromium + chromium-driver, `make browser`) driven by selenium, for page tests.

WebGL renders in software (SwiftShader); networking the browser does by itself is switched off, so
the page loads from the viewer alone.
"""

from __future__ import annotations

import shutil
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np

CHROMIUM = Path('/usr/bin/chromium')
CHROMEDRIVER = Path('/usr/bin/chromedriver')
FLAGS = ('--headless=new', '--no-sandbox', '--disable-gpu', '--disable-quic', '--no-first-run',
         '--disable-background-networking', '--disable-component-update', '--disable-sync',
         '--use-angle=swiftshader', '--enable-unsafe-swiftshader')


def available() -> bool:
    """Whether the browser and its driver are installed."""
    return CHROMIUM.is_file() and CHROMEDRIVER.is_file()


@contextmanager
def chromium(size: tuple[int, int] = (1400, 900)) -> Iterator[Any]:
    """A selenium Chrome driver on a fresh profile, window `size` [px]; quit (and the profile removed) at the end."""
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    profile = tempfile.mkdtemp(prefix='flop_chromium_')
    options = webdriver.ChromeOptions()
    options.binary_location = str(CHROMIUM)
    for flag in (*FLAGS, f'--user-data-dir={profile}', f'--window-size={size[0]},{size[1]}'):
        options.add_argument(flag)
    driver = webdriver.Chrome(service=Service(str(CHROMEDRIVER)), options=options)
    driver.set_script_timeout(120)  # software WebGL on a loaded machine can hold the page's thread for seconds
    try:
        yield driver
    finally:
        driver.quit()
        shutil.rmtree(profile, ignore_errors=True)


def project(point: np.ndarray, camera: Any) -> tuple[float, float]:
    """Pixel (column, row) of a world point [m] in a viser client's canvas (OpenCV camera: x right, y down, z ahead)."""
    w, x, y, z = camera.wxyz
    rotation = np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                         [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                         [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])
    local = rotation.T @ (np.asarray(point, dtype=float) - camera.position)
    focal = 0.5 * camera.image_height / np.tan(0.5 * camera.fov)
    return (0.5 * camera.image_width + focal * local[0] / local[2],
            0.5 * camera.image_height + focal * local[1] / local[2])
