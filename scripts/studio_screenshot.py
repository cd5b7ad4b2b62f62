"""The README's pictures of ``leather-warp studio``, taken in the system's headless Chromium.

    python3 scripts/studio_screenshot.py     # writes scripts/readme/studio.jpg and studio_ab.jpg

Starts the studio on a free port, waits for the default preset's preview and close-up, takes the
first picture; then pins it as A, moves ``crista.alpha`` to 2.6 and ``sulcus.width`` to 0.2,
waits for the refined close-up of B and takes the A/B split of the close-up.
Needs Debian's ``chromium`` and ``chromium-driver`` and the test extras (selenium).
"""

from __future__ import annotations

import shutil
import socket
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def _save(driver, path: Path) -> None:
    """A screenshot as JPEG (a fifth of the PNG's size; these are photographs of leather)."""
    import io

    from PIL import Image

    Image.open(io.BytesIO(driver.get_screenshot_as_png())).convert("RGB").save(path, quality=88)


def main() -> int:
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service
    from selenium.webdriver.common.by import By
    from selenium.webdriver.support.ui import Select, WebDriverWait

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    out = ROOT / "scripts" / "readme"
    with tempfile.TemporaryDirectory() as tmp:
        proc = subprocess.Popen([sys.executable, "-m", "leather_warp", "studio", "--port", str(port), "--root", tmp],
                                stdout=subprocess.PIPE, text=True)
        proc.stdout.readline()
        options = webdriver.ChromeOptions()
        for arg in ("--headless=new", "--no-sandbox", "--disable-gpu", "--window-size=1400,1000",
                    "--hide-scrollbars"):
            options.add_argument(arg)
        options.binary_location = shutil.which("chromium") or "/usr/bin/chromium"
        driver = webdriver.Chrome(service=Service(shutil.which("chromedriver") or "/usr/bin/chromedriver"),
                                  options=options)
        wait = WebDriverWait(driver, 120, poll_frequency=0.1)
        try:
            driver.get(f"http://127.0.0.1:{port}/")
            render = driver.find_element(By.ID, "render")
            wait.until(lambda d: render.get_attribute("data-spp") == "64")
            _save(driver, out / "studio.jpg")
            driver.find_element(By.ID, "pin").click()
            for name, value in (("crista.alpha", "2.6"), ("sulcus.width", "0.2")):
                box = driver.find_element(By.ID, f"f-{name}")
                box.clear()
                box.send_keys(value)
            tile = driver.find_element(By.ID, "preview-tile")
            wait.until(lambda d: tile.get_attribute("data-variant") not in ("0", "1"))
            # B's own close-up, refined: the old one keeps data-spp 64 until B's first pass
            wait.until(lambda d: render.get_attribute("data-variant") == tile.get_attribute("data-variant")
                       and render.get_attribute("data-spp") == "64"
                       and d.find_element(By.ID, "job-state").get_attribute("data-state") != "running")
            Select(driver.find_element(By.ID, "compare-map")).select_by_value("render.png")
            driver.execute_script("document.getElementById('views').scrollIntoView()")
            driver.implicitly_wait(1)
            _save(driver, out / "studio_ab.jpg")
        finally:
            driver.quit()
            proc.terminate()
            proc.wait(timeout=30)
    print(f"wrote {out / 'studio.jpg'} and {out / 'studio_ab.jpg'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
