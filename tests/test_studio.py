"""leather-warp studio: the form comes from the declarations, the engine's caching, cancelling and
safety, and the whole app driven in the system's headless Chromium."""

from __future__ import annotations

import dataclasses
import os
import shutil
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

from leather_warp.generate import initial_mesh, output_files
from leather_warp.params import LeatherParams, ParamError, _SECTIONS, describe_fields, load_config
from leather_warp.studio import Engine, Request, check_export_name, validate
from same_files import assert_same_files

SMALL = {"mesh.side": 16, "crease.depth": 0.0}


def test_every_parameter_is_described_with_its_range_unit_and_help():
    fields = {f.name: f for f in describe_fields()}
    names = {"seed"} | {f"{s}.{f.name}" for s, cls in _SECTIONS.items() for f in dataclasses.fields(cls)}
    assert set(fields) == names
    for f in fields.values():
        assert f.help, f.name
        if f.kind in ("int", "float"):
            assert f.lo is not None and f.hi is not None, f.name
    assert fields["crista.alpha"].lo == 0.5 and fields["crista.alpha"].hi == 3.0
    assert fields["sulcus.width"].unit == "a" and fields["grain.direction"].unit == "degrees"
    assert fields["growth.spring_stiffness"].unit == "M/step²" and fields["maps.size"].unit == "pixels"
    assert fields["color.name"].choices[:2] == ("dark-brown", "black")
    assert fields["mesh.side"].kind == "pair" and fields["mesh.side"].default == "48"
    assert fields["maps.material"].kind == "bool"


def test_a_bad_value_gets_the_command_lines_message_beside_its_field():
    _, errors = validate(Request(values={"crista.alpha": 9, "sulcus.width": 0.1}))
    cli = subprocess.run([sys.executable, "-m", "leather_warp", "generate", "--set", "crista.alpha=9", "--out",
                          os.devnull], capture_output=True, text=True)
    assert cli.returncode == 2
    assert list(errors) == ["crista.alpha"]
    assert cli.stderr.strip() == f"leather-warp: error: {errors['crista.alpha']}"
    # a combination that no single field breaks is put on the field it names
    _, errors = validate(Request(values={"mesh.border": "free"}))
    assert list(errors) == ["mesh.border"] and "mesh.kind" in errors["mesh.border"]
    _, errors = validate(Request(values={"crista.nope": 1}))
    assert "crista.nope" in errors
    params, errors = validate(Request(preset="pebble", values={"seed": 3}))
    assert not errors and params.seed == 3


def test_a_relative_grain_field_is_the_studios_folders(tmp_path, monkeypatch):
    """As by --set: against the studio's current folder, so the export's child process, which reads
    a params.toml in another folder, finds the same image."""
    from PIL import Image

    Image.new("L", (4, 4)).save(tmp_path / "f.png")
    monkeypatch.chdir(tmp_path)
    params, errors = validate(Request(values={"grain.amount": 0.3, "grain.field": "f.png"}))
    assert not errors and params.grain.field == str(tmp_path / "f.png")
    _, errors = validate(Request(values={"grain.amount": 0.3, "grain.field": "nope.png"}))
    assert "is not a file" in errors["grain.field"]


def test_export_names_cannot_leave_the_root(tmp_path):
    root = tmp_path / "root"
    root.mkdir()
    outside = tmp_path / "outside"
    outside.mkdir()
    (root / "link").symlink_to(outside)
    (root / "file").write_text("x")
    assert check_export_name(root, "a/b-1.2_c") == root.resolve() / "a" / "b-1.2_c"
    for bad in ["", "..", "../x", "a/../../x", "/tmp/x", "a\\..\\x", "link", "link/x", "file/x", "./x", "a//b",
                "x" * 80, "a b", "~/x"]:
        with pytest.raises(ParamError, match="export folder"):
            check_export_name(root, bad)
    assert not any(outside.iterdir())


def _wait(engine: Engine, job: int, timeout: float = 120.0) -> dict:
    t = time.monotonic()
    while time.monotonic() - t < timeout:
        s = engine.status()
        if s["id"] == job and s["state"] in ("done", "failed", "cancelled"):
            return s
        time.sleep(0.02)
    raise AssertionError(f"job {job} did not finish: {engine.status()}")


@pytest.fixture
def engine(tmp_path):
    e = Engine(tmp_path / "root", render=False)
    yield e
    e.close()


def test_a_newer_change_cancels_the_running_preview_and_the_growth_is_reused(engine):
    slow = Request(values={**SMALL, "mesh.side": 40}, preview_size=256)
    first, errors = engine.submit(slow)
    assert not errors
    while "growth" not in engine.status()["stage"]:
        time.sleep(0.005)
    second, _ = engine.submit(Request(values=SMALL, preview_size=256))
    s = _wait(engine, second)
    assert s["state"] == "done" and s["variant"]["id"] == second
    assert engine.variant(first) is None  # the first was stopped before it published anything
    simulated = engine.simulations
    # only the crista changes: the same grown mesh, no simulation
    third, _ = engine.submit(Request(values={**SMALL, "crista.alpha": 1.3}, preview_size=256))
    s = _wait(engine, third)
    assert s["state"] == "done"
    a, b = engine.variant(second), engine.variant(third)
    assert engine.simulations == simulated and a.stats["steps"] == b.stats["steps"]
    assert a.stats["morans_i"] == b.stats["morans_i"]
    assert (b.folder / "preview.png").read_bytes() != (a.folder / "preview.png").read_bytes()
    assert b.params.crista.alpha == 1.3 and b.params.maps.size == 1024  # the export size stays
    # a change of the export size alone regenerates nothing: the same job answers
    same, errors = engine.submit(Request(values={**SMALL, "crista.alpha": 1.3, "maps.size": 2048}, preview_size=256))
    assert same == third and not errors
    _, errors = engine.submit(Request(values={**SMALL, "crista.alpha": 1.3, "maps.size": 5}, preview_size=256))
    assert "maps.size" in errors  # and is still checked


def test_the_cancel_button_stops_a_long_preview_and_an_export(engine, tmp_path):
    job, _ = engine.submit(Request(values={**SMALL, "mesh.side": 64}, preview_size=256))
    while "growth" not in engine.status()["stage"]:
        time.sleep(0.005)
    engine.cancel()
    assert _wait(engine, job, timeout=10)["state"] == "cancelled" and engine.variant(job) is None
    # an export is the command line in a child: cancelling interrupts it, nothing is left behind
    job, _ = engine.export(Request(values={**SMALL, "mesh.side": 64, "maps.size": 256}), "stopped")
    while "export" not in engine.status()["stage"]:
        time.sleep(0.005)
    time.sleep(1.0)  # inside the growth
    engine.cancel()
    s = _wait(engine, job, timeout=20)
    assert s["state"] == "cancelled" and s["last_export"]["state"] == "cancelled"
    assert not (engine.root / "stopped").exists() or not any((engine.root / "stopped").iterdir())


def test_the_command_line_refuses_a_bad_port_and_warns_of_a_public_host(tmp_path):
    bad = subprocess.run([sys.executable, "-m", "leather_warp", "studio", "--port", "70000"], capture_output=True,
                         text=True)
    assert bad.returncode == 2 and bad.stderr.strip().splitlines() == [
        "leather-warp: error: --port = 70000 is out of range: allowed 1 <= port <= 65535"]
    (tmp_path / "a-file").write_text("x")
    unmade = subprocess.run([sys.executable, "-m", "leather_warp", "studio", "--root", str(tmp_path / "a-file" / "x")],
                            capture_output=True, text=True)
    assert unmade.returncode == 2 and unmade.stderr.count("\n") == 1 and "is not a folder that can be made" in unmade.stderr
    with socket.socket() as busy:
        busy.bind(("127.0.0.1", 0))
        busy.listen()
        port = busy.getsockname()[1]
        taken = subprocess.run([sys.executable, "-m", "leather_warp", "studio", "--port", str(port), "--root",
                                str(tmp_path)], capture_output=True, text=True)
    assert taken.returncode == 2 and "cannot be listened on" in taken.stderr and "Traceback" not in taken.stderr
    port = _free_port()
    root = tmp_path / "exports" / "here"
    proc = subprocess.Popen([sys.executable, "-m", "leather_warp", "studio", "--host", "0.0.0.0", "--port", str(port),
                             "--root", str(root), "--no-render"], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True)
    try:
        warning = [proc.stderr.readline() for _ in range(3)]
        assert "NOT only on this machine" in warning[1] and "0.0.0.0" in warning[1]
        assert f":{port}/" in proc.stdout.readline()
    finally:
        proc.terminate()
        proc.wait(timeout=20)
    assert not (tmp_path / "exports").exists()  # the folder is made by the first export, not on start


def test_a_domain_too_large_to_preview_is_refused_at_once(engine):
    job, errors = engine.submit(Request(values={"mesh.side": 1024}))
    assert job == 0 and errors == {"mesh.side": "mesh.side = 1024 is too large to preview (1048576 cells): the "
                                                "studio previews up to 65536 cells (256x256); export makes any size"}
    job, errors = engine.submit(Request(values={"mesh.side": "720x300"}))
    assert job == 0 and "720x300" in errors["mesh.side"]


def test_a_simulated_growth_shows_a_draft_first_then_the_settled_variant(engine):
    job, _ = engine.submit(Request(values={**SMALL, "seed": 5}, preview_size=256))
    seen = set()
    while engine.status()["state"] != "done" or engine.status()["id"] != job:
        v = engine.status()["variant"]
        if v:
            seen.add((v["id"], v["draft"]))
        time.sleep(0.002)
    assert (-job, True) in seen and engine.status()["variant"]["id"] == job
    assert not engine.pin(-job)  # a draft cannot be pinned
    final = engine.variant(job)
    assert not final.draft and final.stats["converged"] and engine.variant(-job) is None  # the draft is gone
    # the draft was the mesh after the damped phase: settle_after steps
    assert final.stats["steps"] > final.params.growth.settle_after


def test_the_statistics_are_the_growths(engine):
    job, _ = engine.submit(Request(values=SMALL, preview_size=256))
    _wait(engine, job)
    st = engine.variant(job).stats
    corners = {int(k): v for k, v in st["corners"].items()}
    vertices = initial_mesh(engine.variant(job).params).vertex_count
    assert sum(corners.values()) == st["cells"] == vertices  # one polygonal crista per vertex
    assert min(k for k, v in corners.items() if v) >= 4 and sum(st["area_ratio"]["counts"]) == 2 * vertices
    assert 0.1 < st["morans_i"] < 1 and st["area_ratio"]["p5"] < st["area_ratio"]["mean"] < st["area_ratio"]["p95"]
    assert st["converged"]


def test_an_export_is_a_whole_set_that_generate_reproduces(engine, tmp_path):
    values = {**SMALL, "maps.size": 128, "crista.alpha": 1.4}
    job, errors = engine.export(Request(values=values), "runs/first")
    assert not errors
    s = _wait(engine, job)
    assert s["state"] == "done", s
    result = s["last_export"]["result"]
    folder = Path(result["folder"])
    assert folder == (tmp_path / "root" / "runs" / "first").resolve()
    params = load_config(folder / "params.toml")
    assert params == LeatherParams().replace(values)
    assert sorted(result["files"]) == sorted(output_files(params))
    again = tmp_path / "again"
    subprocess.run([sys.executable, "-m", "leather_warp", "generate", "--config", str(folder / "params.toml"),
                    "--out", str(again)], check=True, capture_output=True)
    assert_same_files(again, folder, output_files(params))
    job, errors = engine.export(Request(values=values), "../escape")
    assert job == 0 and "export" in errors
    # the same name again: refused (the first export stays), unless replace
    job, errors = engine.export(Request(values={**values, "crista.alpha": 1.8}), "runs/first")
    assert job == 0 and "already holds files" in errors["export"] and "'replace'" in errors["export"]
    assert load_config(folder / "params.toml") == params
    job, errors = engine.export(Request(values={**values, "crista.alpha": 1.8}), "runs/first", replace=True)
    assert not errors and _wait(engine, job)["state"] == "done"
    assert load_config(folder / "params.toml").crista.alpha == 1.8


def test_an_export_from_beside_a_folder_named_leather_warp_runs_the_installed_package(engine, tmp_path,
                                                                                       monkeypatch):
    """The studio started from the parent of a clone: the export's child must not import the
    ``leather_warp`` folder of the working directory."""
    decoy = tmp_path / "cwd" / "leather_warp"
    decoy.mkdir(parents=True)  # a package that wins over any install when it is first on sys.path
    (decoy / "__init__.py").write_text("raise ImportError('the decoy in the working directory was imported')\n")
    monkeypatch.chdir(tmp_path / "cwd")
    job, errors = engine.export(Request(values={**SMALL, "maps.size": 64}), "beside")
    assert not errors
    s = _wait(engine, job)
    assert s["state"] == "done", s


def test_a_failing_job_is_reported_and_the_engine_goes_on(engine):
    engine.root.mkdir(parents=True, exist_ok=True)  # made by the first export otherwise
    (engine.root / "taken").write_text("x")
    job, errors = engine.export(Request(values=SMALL), "taken")
    assert job == 0 and "is a file" in errors["export"]
    # a direction-field "image" that is no image passes the form (the file is there) and fails in the job
    (engine.root / "text.png").write_text("not an image")
    field = str(engine.root / "text.png")
    job, errors = engine.submit(Request(values={**SMALL, "grain.amount": 0.3, "grain.field": field}, preview_size=256))
    assert not errors
    s = _wait(engine, job)
    assert s["state"] == "failed" and "grain.field" in s["message"] and "\n" not in s["message"]
    job, _ = engine.submit(Request(values=SMALL, preview_size=256))
    assert _wait(engine, job)["state"] == "done"


def test_a_growth_that_folds_cells_fails_its_preview_with_one_line(engine):
    """A gain the springs and the barrier cannot hold folds cells over: the preview fails with the
    command line's message instead of showing folds as leather, and the engine goes on."""
    made, maps = [], engine._maps

    def recording(*a, **k):
        made.append(k.get("draft", False))
        return maps(*a, **k)

    engine._maps = recording
    job, errors = engine.submit(Request(values={**SMALL, "growth.gain": 0.2}, preview_size=256))
    assert not errors
    s = _wait(engine, job)
    assert s["state"] == "failed" and "inside out" in s["message"] and "growth.gain = 0.2" in s["message"]
    assert made == []  # no draft either: its cells had folded already after the damped phase
    assert "\n" not in s["message"]
    # its draft (made after the damped phase, before the fold was found) is not the newest leather
    assert s["variant"] is None or not s["variant"]["draft"], s["variant"]
    assert engine.variant(-job) is None
    job, _ = engine.submit(Request(values=SMALL, preview_size=256))
    assert _wait(engine, job)["state"] == "done"


def test_a_reloaded_page_gets_every_field_of_the_form_last_sent(engine):
    """The API's partial form (the docs' example) left 47 fields empty on a reload, and a change of
    maps.size alone (which the preview does not show) was lost."""
    job, errors = engine.submit(Request(values={**SMALL, "crista.alpha": 2.4}, preview_size=256))
    assert not errors and _wait(engine, job)["state"] == "done"
    form = engine.last_form
    assert set(form.values) == {f.name for f in describe_fields()}  # every field, from the preset
    assert form.values["crista.alpha"] == 2.4 and form.values["crista.cells"] == "polygons"
    same, _ = engine.submit(Request(values={**SMALL, "crista.alpha": 2.4, "maps.size": 2048}, preview_size=256))
    assert same == job and engine.last_form.values["maps.size"] == 2048  # kept, though nothing regenerates


def test_the_same_values_after_a_failed_or_cancelled_preview_run_again(engine):
    """After Cancel (or a failure) the same form answered with the stopped job: nothing ran."""
    form = Request(values={**SMALL, "mesh.side": 64}, preview_size=256)
    job, _ = engine.submit(form)
    while "growth" not in engine.status()["stage"]:
        time.sleep(0.005)
    engine.cancel()
    assert _wait(engine, job, timeout=10)["state"] == "cancelled"
    again, _ = engine.submit(Request(values=SMALL, preview_size=256))  # another form, then the first again
    _wait(engine, again)
    fold = Request(values={**SMALL, "growth.gain": 0.2}, preview_size=256)
    failed, _ = engine.submit(fold)
    assert _wait(engine, failed)["state"] == "failed"
    retry, _ = engine.submit(fold)
    assert retry != failed  # a new job, not the failed one's answer
    _wait(engine, retry)


def test_a_second_export_into_the_folder_being_written_is_refused(engine):
    first, errors = engine.export(Request(values=SMALL), "twice")
    assert not errors
    second, errors = engine.export(Request(values=SMALL), "twice")
    assert second == 0 and "being written by the export already running" in errors["export"]
    assert _wait(engine, first)["state"] == "done"


def test_a_number_of_a_few_allowed_values_is_a_choice():
    """maps.normal_bits had a slider over 8..16 whose 9..15 were refused."""
    bits = next(f for f in describe_fields() if f.name == "maps.normal_bits")
    assert bits.choices == (8, 16) and bits.allowed == "one of 8, 16"
    field = next(f for f in describe_fields() if f.name == "grain.field")
    assert field.allowed == 'a file path, or "" for none'


# -- the real browser ----------------------------------------------------------------------------
CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
CHROMEDRIVER = shutil.which("chromedriver")


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _open_settled(driver, wait, url):
    """Open the studio's page and wait for its first settled preview (the growth's draft, a
    negative variant id, comes before it); the preview tile."""
    from selenium.webdriver.common.by import By

    driver.get(url)
    tile = driver.find_element(By.ID, "preview-tile")
    wait.until(lambda d: int(tile.get_attribute("data-variant")) > 0)
    return tile


def _chrome(width: int, height: int):
    """Headless Chromium with a window of ``width`` × ``height``, and a 90 s wait on it."""
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service
    from selenium.webdriver.support.ui import WebDriverWait

    options = webdriver.ChromeOptions()
    for arg in ("--headless=new", "--no-sandbox", "--disable-gpu", f"--window-size={width},{height}"):
        options.add_argument(arg)
    options.binary_location = CHROMIUM
    driver = webdriver.Chrome(service=Service(CHROMEDRIVER), options=options)
    return driver, WebDriverWait(driver, 90, poll_frequency=0.05)


@pytest.fixture
def studio(tmp_path):
    port = _free_port()
    root = tmp_path / "exports"
    proc = subprocess.Popen([sys.executable, "-m", "leather_warp", "studio", "--port", str(port), "--root", str(root)],
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    line = proc.stdout.readline()
    assert f"http://127.0.0.1:{port}/" in line, line
    deadline = time.monotonic() + 60  # the line comes as uvicorn starts, before it listens
    while True:
        try:
            socket.create_connection(("127.0.0.1", port), timeout=1).close()
            break
        except OSError:
            assert time.monotonic() < deadline and proc.poll() is None, "the studio did not start listening"
            time.sleep(0.05)
    yield f"http://127.0.0.1:{port}/", root, proc
    proc.terminate()
    proc.wait(timeout=20)


@pytest.mark.skipif(not (CHROMIUM and CHROMEDRIVER), reason="needs Debian's chromium and chromium-driver "
                    "(apt-get install chromium chromium-driver, as .ci/run does)")
def test_the_studio_in_a_real_browser(studio, tmp_path):
    from selenium.webdriver.common.by import By
    from selenium.webdriver.common.keys import Keys

    url, root, proc = studio
    driver, wait = _chrome(1500, 1000)
    try:
        tile = _open_settled(driver, wait, url)  # a draft (a negative id) comes first, then the settled one
        first = tile.get_attribute("data-variant")
        wait.until(lambda d: int(d.find_element(By.ID, "render").get_attribute("data-spp")) > 0)
        # the 512² preview's texels cover 1.5 pixels of the 360-pixel close-up: the caption says so
        caption = driver.find_element(By.ID, "render-caption").text
        assert ("each texel of the 512² preview covers 1.5 pixels of this close-up" in caption
                and "the 1024² preview renders them smooth" in caption), caption
        driver.find_element(By.ID, "pin").click()  # A/B: the first variant is A
        ab = driver.find_element(By.ID, "ab")
        wait.until(lambda d: ab.is_displayed())
        # a slider moved with the keyboard, as a user does: the preview changes
        slider = driver.find_element(By.CSS_SELECTOR, 'input[type=range][name="crista.alpha"]')
        slider.send_keys(Keys.ARROW_RIGHT * 30)
        box = driver.find_element(By.ID, "f-crista.alpha")
        assert float(box.get_attribute("value")) == pytest.approx(2.3)
        wait.until(lambda d: tile.get_attribute("data-variant") not in ("0", first))
        second = tile.get_attribute("data-variant")
        a_src = driver.find_element(By.ID, "ab-a").get_attribute("src")
        wait.until(lambda d: f"/variant/{second}/" in d.find_element(By.ID, "ab-b").get_attribute("src"))
        assert f"/variant/{first}/preview.png" in a_src
        # a bad value: the command line's message beside the control, and the server goes on
        box.clear()
        box.send_keys("9")
        error = driver.find_element(By.CSS_SELECTOR, '.field-error[data-for="crista.alpha"]')
        wait.until(lambda d: "out of range" in error.text)
        assert error.text == "crista.alpha = 9.0 is out of range: allowed 0.5 <= alpha <= 3.0"
        box.clear()
        box.send_keys("abc")  # named as typed, not as an empty field
        wait.until(lambda d: "is not a number" in error.text)
        assert error.text.startswith("crista.alpha = 'abc' is not a number")
        box.clear()
        box.send_keys("2,3")  # a decimal comma reads as a point
        wait.until(lambda d: error.text == "")
        assert float(slider.get_attribute("value")) == pytest.approx(2.3)
        # an open end of a range is not on its slider: spring_stiffness must be above 0
        spring = driver.find_element(By.CSS_SELECTOR, 'input[type=range][name="growth.spring_stiffness"]')
        assert float(spring.get_attribute("min")) > 0.0
        # a reload takes up the form the session shows, not the preset's defaults
        driver.refresh()
        wait.until(lambda d: d.find_elements(By.ID, "f-crista.alpha"))
        box = driver.find_element(By.ID, "f-crista.alpha")
        wait.until(lambda d: box.get_attribute("value") not in ("", None))
        assert float(box.get_attribute("value")) == pytest.approx(2.3)
        tile = driver.find_element(By.ID, "preview-tile")
        slider = driver.find_element(By.CSS_SELECTOR, 'input[type=range][name="crista.alpha"]')
        # export: a whole set that the command shown reproduces byte for byte
        name = driver.find_element(By.ID, "export-name")
        name.clear()
        name.send_keys("../outside")
        driver.find_element(By.ID, "export-button").click()
        export_error = driver.find_element(By.CSS_SELECTOR, '.field-error[data-for="export"]')
        wait.until(lambda d: "not allowed" in export_error.text)
        name.clear()
        name.send_keys("browser-test")
        driver.find_element(By.ID, "export-button").click()
        result = driver.find_element(By.ID, "export-result")
        wait.until(lambda d: result.is_displayed())
        folder = Path(result.get_attribute("data-folder"))
        assert folder == (root / "browser-test").resolve()
        command = driver.find_element(By.ID, "export-command").text
        assert command == f"leather-warp generate --config {folder / 'params.toml'} --out {folder}"
        toml = driver.find_element(By.ID, "export-toml").text
        assert "alpha = 2.3" in toml
        artifacts = os.environ.get("LEATHER_WARP_ARTIFACTS")
        if artifacts:
            Path(artifacts).mkdir(parents=True, exist_ok=True)
            driver.save_screenshot(str(Path(artifacts) / "studio.png"))
    finally:
        driver.quit()
    params = load_config(folder / "params.toml")
    assert params.crista.alpha == 2.3
    again = tmp_path / "again"
    subprocess.run([sys.executable, "-m", "leather_warp", "generate", "--config", str(folder / "params.toml"),
                    "--out", str(again)], check=True, capture_output=True)
    assert_same_files(again, folder, output_files(params))
    assert proc.poll() is None  # the server survived the bad value and the bad path


@pytest.mark.skipif(not (CHROMIUM and CHROMEDRIVER), reason="needs Debian's chromium and chromium-driver "
                    "(apt-get install chromium chromium-driver)")
def test_the_page_marks_a_failed_preview_and_fits_a_narrow_window(studio):
    """An artist's trial: a failed preview left the earlier variant's maps looking current, its
    message cut off and the same values unable to run again; at 800 px the header hid the top of
    the controls and the tile overflowed; normal_bits was a slider of refused values; Infinity
    was sent as null."""
    from selenium.webdriver.common.by import By
    from selenium.webdriver.support.ui import Select

    url, _, _ = studio
    driver, wait = _chrome(800, 900)
    try:
        tile = _open_settled(driver, wait, url)
        header = driver.find_element(By.TAG_NAME, "header").rect
        aside = driver.find_element(By.ID, "controls").rect
        assert aside["y"] >= header["y"] + header["height"] - 1  # not under the header
        width = driver.execute_script("return document.documentElement.scrollWidth")
        assert width <= 800, width  # nothing wider than the window
        assert driver.find_element(By.ID, "f-maps.normal_bits").tag_name == "select"
        driver.execute_script("document.querySelectorAll('details.section').forEach((d) => (d.open = true))")
        side = driver.find_element(By.ID, "f-mesh.side")
        driver.execute_script("arguments[0].scrollIntoView()", side)
        side.clear()
        side.send_keys("16")
        wait.until(lambda d: int(tile.get_attribute("data-variant")) > 1)
        shown = tile.get_attribute("data-variant")
        gain = driver.find_element(By.ID, "f-growth.gain")
        driver.execute_script("arguments[0].scrollIntoView()", gain)
        gain.clear()
        gain.send_keys("0.2")
        maps = driver.find_element(By.ID, "maps")
        wait.until(lambda d: "stale" in maps.get_attribute("class"))
        error = driver.find_element(By.CSS_SELECTOR, '.field-error[data-for="growth.gain"]')
        assert "inside out" in error.text and gain.get_attribute("aria-invalid") == "true"
        assert "inside out" in driver.find_element(By.ID, "job-stage").get_attribute("title")
        assert tile.get_attribute("data-variant") == shown
        gain.clear()
        gain.send_keys("0.04")  # back to a good value: a new variant, not stale
        wait.until(lambda d: tile.get_attribute("data-variant") != shown and "stale" not in maps.get_attribute("class"))
        alpha = driver.find_element(By.ID, "f-crista.alpha")
        alpha.clear()
        alpha.send_keys("Infinity")
        alpha_error = driver.find_element(By.CSS_SELECTOR, '.field-error[data-for="crista.alpha"]')
        wait.until(lambda d: "Infinity" in alpha_error.text)
        Select(driver.find_element(By.ID, "f-maps.normal_bits")).select_by_value("16")
    finally:
        driver.quit()


def test_a_new_session_reads_the_growth_that_an_earlier_one_simulated(tmp_path, monkeypatch):
    # the studio fills and reads the disk cache of grown meshes that generate uses
    monkeypatch.setenv("LEATHER_WARP_CACHE", "on")
    monkeypatch.setenv("LEATHER_WARP_CACHE_DIR", str(tmp_path / "cache"))
    stats = []
    for session in ("first", "second"):
        e = Engine(tmp_path / session, render=False)
        try:
            job, errors = e.submit(Request(values=SMALL, preview_size=256))
            assert not errors and _wait(e, job)["state"] == "done"
            stats.append((e.simulations, e.variant(job).stats["steps"], e.variant(job).stats["morans_i"]))
        finally:
            e.close()
    assert stats[0][0] == 1 and stats[1][0] == 0  # the second session simulated nothing
    assert stats[0][1:] == stats[1][1:] and len(list((tmp_path / "cache").glob("*.npz"))) >= 1


def test_the_studio_starts_from_a_params_toml(tmp_path):
    import json
    import urllib.request

    config = tmp_path / "params.toml"
    start = LeatherParams().replace({"crista.alpha": 1.4, "mesh.side": [36, 24], "maps.size": [720, 480], "seed": 5})
    config.write_text(start.to_toml())
    port = _free_port()
    proc = subprocess.Popen([sys.executable, "-m", "leather_warp", "studio", "--port", str(port), "--root",
                             str(tmp_path / "exports"), "--no-render", "--config", str(config)],
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        assert f"http://127.0.0.1:{port}/" in proc.stdout.readline()
        deadline = time.monotonic() + 60
        while True:  # the line comes just before the server listens
            try:
                with urllib.request.urlopen(f"http://127.0.0.1:{port}/api/fields", timeout=30) as r:
                    meta = json.loads(r.read())
                break
            except OSError:
                if time.monotonic() > deadline:
                    raise
                time.sleep(0.1)
    finally:
        proc.terminate()
        proc.wait(timeout=20)
    assert meta["start"]["name"] == str(config)
    assert LeatherParams().replace(meta["start"]["values"]) == start  # the form's values make the same params
    bad = tmp_path / "bad.toml"
    bad.write_text("[crista]\nalpha = 9\n")
    proc = subprocess.run([sys.executable, "-m", "leather_warp", "studio", "--config", str(bad)],
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2 and proc.stderr.count("\n") == 1 and "crista.alpha" in proc.stderr


@pytest.fixture
def api(engine):
    """The studio's app over ``engine``, served by uvicorn in a thread; ``call(path, body)``
    posts raw bytes or JSON and returns ``(status, decoded JSON)``."""
    import json
    import threading
    import urllib.error
    import urllib.request

    import uvicorn

    from leather_warp.studio.app import create_app

    port = _free_port()
    server = uvicorn.Server(uvicorn.Config(create_app(engine), host="127.0.0.1", port=port, log_level="critical"))
    thread = threading.Thread(target=server.run, daemon=True)
    thread.start()
    deadline = time.monotonic() + 30
    while not server.started:
        assert time.monotonic() < deadline and thread.is_alive()
        time.sleep(0.05)

    def call(path, body=None, *, raw=None):
        data = raw if raw is not None else None if body is None else json.dumps(body).encode()
        req = urllib.request.Request(f"http://127.0.0.1:{port}{path}", data=data, method="POST" if data else "GET",
                                     headers={"Content-Type": "application/json"})
        try:
            with urllib.request.urlopen(req, timeout=30) as r:
                return r.status, json.loads(r.read())
        except urllib.error.HTTPError as exc:
            return exc.code, json.loads(exc.read())

    yield call
    server.should_exit = True
    thread.join(timeout=20)


@pytest.mark.parametrize("path, body, raw, key, expect", [
    ("/api/preview", {"preview_size": "abc"}, None, "preview_size", "preview size = 'abc' is not allowed: one of"),
    ("/api/preview", {"bogus": 1}, None, "bogus", "bogus is not a field of this request: allowed preset, values"),
    ("/api/preview", {"values": {"crista.nope": 1}}, None, "crista.nope", "allowed alpha, cells"),
    ("/api/preview", {"values": [1]}, None, "values", "is not an object"),
    ("/api/preview", {"values": []}, None, "values", "values = [] is not an object"),
    ("/api/preview", {"values": ""}, None, "values", "is not an object"),
    ("/api/preview", None, b"{not json", "", "the request body cannot be read"),
    ("/api/preview", [1, 2], None, "", "the body is list: allowed a JSON object"),
    ("/api/export", {"name": "x", "replace": "yes"}, None, "replace", "replace = 'yes' is not true or false"),
    ("/api/export", {"name": 3}, None, "name", "name = 3 is not text"),
])
def test_the_http_api_answers_a_bad_body_with_its_errors(api, path, body, raw, key, expect):
    status, answer = api(path, body, raw=raw)
    assert status == 422 and set(answer) == {"errors"} and expect in answer["errors"][key], answer


def test_a_bad_path_parameter_keeps_fastapis_answer(api):
    status, answer = api("/api/variant/abc/stats")
    assert status == 422 and "detail" in answer and "errors" not in answer


def test_without_render_the_render_says_it_never_comes(api, engine):
    status, answer = api("/api/preview", {"values": SMALL, "preview_size": 256})
    assert status == 200
    _wait(engine, answer["job"])
    variant = engine.status()["variant"]["id"]
    status, answer = api(f"/api/variant/{variant}/render.png")
    assert status == 404 and "--no-render" in answer["detail"]


def test_a_finished_jobs_elapsed_is_its_duration(engine):
    """/api/status's elapsed kept counting after the job ended; a script could not read a job's
    duration from it (and the raw clock value it came from is not shown)."""
    import time

    job, errors = engine.submit(Request(values=SMALL))
    assert not errors
    s = _wait(engine, job, timeout=60)
    assert s["state"] == "done" and "started" not in s and "ended" not in s
    first = s["elapsed"]
    time.sleep(0.3)
    assert engine.status()["elapsed"] == first > 0
