"""The cockpit in a real browser: a running driver, the viewer, headless Chromium (selenium).

The page loads from the viewer alone (no internet), its canvas shows the tube where the tip is (the
tip projected with the browser's own camera, reported back to the viewer), a setpoint typed into the
page's setpoint fields reaches `tip_setpoint` and a pressure slider moved in the page (its thumb, by keyboard) reaches
`pressure_command` (and the driver, which colours the tube). The 3D drag handle itself is not driven:
a gizmo drag from selenium needs the handle's pixel arrows, which the fields make unnecessary.
FLOP_VIEWER_SCREENSHOT=path keeps the screenshot (docs/viewer_screenshot.png is made so).
"""

from __future__ import annotations

import io
import os
import shutil

import numpy as np
import pytest
from geometry_msgs.msg import PointStamped
from rclpy.parameter import Parameter
from std_msgs.msg import Float64MultiArray

from flop_ros.nodes.viewer import ViewerNode
from flop_ros.testing import wait_for
from test.integration import browser

pytestmark = pytest.mark.skipif(not browser.available(), reason='needs /usr/bin/chromium and chromedriver '
                                '(`make browser` installs them; .ci/run does)')
PAGE_TIMEOUT = 60.0  # [s] software WebGL on a busy 2-core machine is slow to first frame


def screenshot(driver) -> np.ndarray:
    from PIL import Image
    return np.asarray(Image.open(io.BytesIO(driver.get_screenshot_as_png())).convert('RGB')).astype(int)


def tube_pixels(image: np.ndarray, column: float, row: float, half: int = 4) -> float:
    """Fraction of pixels around (column, row) in the tube's colours (blue at 0 Pa to red at the bound, not grey)."""
    r0, c0 = int(round(row)), int(round(column))
    patch = image[max(r0 - half, 0):r0 + half + 1, max(c0 - half, 0):c0 + half + 1]
    spread = patch.max(axis=2) - patch.min(axis=2)  # the grid, the background and text are grey
    return float(np.mean(spread > 60))


def test_the_page_shows_the_arm_and_its_controls_reach_the_topics(ros, launcher, tmp_path):
    from selenium.webdriver.common.by import By
    from selenium.webdriver.common.keys import Keys

    driver_process = launcher.start('stiff_flop_driver', {'visual_rate_hz': 30.0})
    view = ros.add(ViewerNode(context=ros.context, parameter_overrides=[Parameter('port', value=0)]))
    commands = ros.collect(Float64MultiArray, 'pressure_command')
    setpoints = ros.collect(PointStamped, 'tip_setpoint')
    wait_for(lambda: view.telemetry.snapshot().backbone is not None, 60.0, 'the driver\'s backbone in the viewer')
    with browser.chromium() as page:
        page.get(view.url)
        wait_for(lambda: 'live' in page.find_element(By.TAG_NAME, 'body').text, PAGE_TIMEOUT, 'the live panel')
        wait_for(lambda: view.server.get_clients(), PAGE_TIMEOUT, 'the page connected')
        client = next(iter(view.server.get_clients().values()))
        wait_for(lambda: client.camera._state.update_timestamp > 0, PAGE_TIMEOUT, 'the camera of the page')

        tip = view.telemetry.snapshot().tip
        image: list[np.ndarray] = []
        column, row = browser.project(tip - np.array([0.0, 0.0, 0.004]), client.camera)  # just inside the tip end
        wait_for(lambda: image.append(screenshot(page)) or tube_pixels(image[-1], column, row) > 0.5, PAGE_TIMEOUT,
                 f'the tube drawn at the tip (pixel {column:.0f}, {row:.0f})')
        base_column, base_row = browser.project(np.array([0.0, 0.0, -0.03]), client.camera)  # above the base: none
        assert tube_pixels(image[-1], base_column, base_row) < 0.2

        # a pressure slider moved in the page (its thumb, from the keyboard: 40 steps of 1 kPa): the command is
        # what the slider shows
        label = page.find_element(By.XPATH, "//label[text()='m0 p1']")
        row_element = label.find_element(By.XPATH, './ancestor::div[3]')
        row_element.find_element(By.CSS_SELECTOR, '[role=slider]').send_keys(*([Keys.ARROW_RIGHT] * 40))
        shown = row_element.find_element(By.CSS_SELECTOR, 'input.mantine-NumberInput-input')
        wait_for(lambda: shown.get_attribute('value') == '40', PAGE_TIMEOUT, 'the slider at 40 kPa')
        kpa = 40.0
        command = commands.wait_until(lambda m: m.data[0] == 1e3 * kpa, PAGE_TIMEOUT, what='40 kPa on input 1')
        assert list(command.data[1:]) == [0.0, 0.0]
        wait_for(lambda: view.telemetry.snapshot().pressures is not None
                 and view.telemetry.snapshot().pressures[0] > 0.5e3 * kpa, 20.0, 'the driver applying it')

        # a setpoint typed into the page's fields [mm]
        fields = page.find_element(By.XPATH, "//label[text()='setpoint [mm]']").find_element(
            By.XPATH, './ancestor::div[3]').find_elements(By.CSS_SELECTOR, 'input.mantine-NumberInput-input')
        fields[0].click()
        fields[0].send_keys(Keys.CONTROL, 'a')
        fields[0].send_keys('-3.5', Keys.TAB)  # the field sends when left
        setpoint = setpoints.wait_until(lambda m: abs(m.point.x + 0.0035) < 1e-9, PAGE_TIMEOUT,
                                        what='x = -3.5 mm from the page')
        assert setpoint.header.frame_id == 'flop_base'
        shot = tmp_path / 'viewer.png'  # the arm bent by the slider's pressure, the handle at the setpoint
        shot.write_bytes(page.get_screenshot_as_png())
    assert driver_process.running()
    target = os.environ.get('FLOP_VIEWER_SCREENSHOT')
    if target:
        shutil.copyfile(shot, target)
