"""leather-warp sweep on a real Dask LocalCluster of 2 workers, quick sizes."""

from __future__ import annotations

import csv
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from leather_warp.generate import output_files
from leather_warp.params import LeatherParams, ParamError, load_config, load_preset
from leather_warp.sweeps import expand, is_whole_set, parse_grid, parse_seeds, read_variants, sweep, variant_id
from same_files import assert_same_files

QUICK = {"mesh.side": 16, "maps.size": 96}


def _index(out: Path) -> list[dict[str, str]]:
    with open(out / "index.csv", newline="") as f:
        return list(csv.DictReader(f))


def test_a_relative_grain_field_is_made_absolute_where_it_was_written(tmp_path, monkeypatch):
    """--grid values against the current folder, --variants rows against the file's folder, so
    every variant's params.toml finds its image from anywhere."""
    from PIL import Image

    here, rows_at = tmp_path / "here", tmp_path / "rows"
    for folder in (here, rows_at):
        folder.mkdir()
        Image.new("L", (4, 4)).save(folder / "f.png")
    monkeypatch.chdir(here)
    base = LeatherParams().replace({"grain.amount": 0.3})
    grid = expand(base, parse_grid(["grain.field=f.png"]))
    rows = expand(base, rows=[{"grain.field": "f.png"}], rows_folder=rows_at)
    assert grid[0].params.grain.field == str(here / "f.png")
    assert rows[0].params.grain.field == str(rows_at / "f.png")
    missing = expand(base, parse_grid(["grain.field=nope.png"]))
    assert missing[0].params is None and "grain.field = 'nope.png' is not a file" in missing[0].error


def test_a_variant_whose_field_image_changed_is_not_whole(tmp_path):
    """The skip test of a rerun: params.toml names the image, the record its bytes."""
    from PIL import Image

    from leather_warp.sweeps import run_variant

    field = tmp_path / "f.png"
    Image.fromarray(np.tile(np.linspace(0, 255, 16).astype(np.uint8), (16, 1)), "L").save(field)
    params = LeatherParams().replace({"mesh.side": 16, "maps.size": 64, "grain.amount": 0.5,
                                      "grain.field": str(field)})
    folder = tmp_path / "v"
    assert run_variant(params.to_toml(), str(folder))["status"] == "done"
    assert is_whole_set(folder, params)
    assert run_variant(params.to_toml(), str(folder))["status"] == "skipped"
    Image.fromarray(np.zeros((16, 16), np.uint8), "L").save(field)  # another image, the same name
    assert not is_whole_set(folder, params)
    assert run_variant(params.to_toml(), str(folder))["status"] == "done"


def test_a_field_path_has_one_spelling(tmp_path, monkeypatch):
    from PIL import Image

    (tmp_path / "cfg").mkdir()
    (tmp_path / "b").mkdir()
    Image.new("L", (4, 4)).save(tmp_path / "cfg" / "f.png")
    monkeypatch.chdir(tmp_path / "b")
    base = LeatherParams().replace({"grain.amount": 0.3})
    by_row = expand(base, rows=[{"grain.field": "f.png"}], rows_folder=Path("../cfg"))
    by_grid = expand(base, parse_grid(["grain.field=../cfg/f.png"]))
    assert by_row[0].params.grain.field == by_grid[0].params.grain.field == str(tmp_path / "cfg" / "f.png")
    assert variant_id(by_row[0].params) == variant_id(by_grid[0].params)


def test_the_grid_expands_as_stated():
    base = load_preset("default").replace(QUICK)
    grid = parse_grid(["crista.alpha=1.3,2,2.7", "sulcus.width=0.1,0.14"])
    assert grid == [("crista.alpha", [1.3, 2, 2.7]), ("sulcus.width", [0.1, 0.14])]
    variants = expand(base, grid, seeds=parse_seeds("0-3"))
    assert len(variants) == 3 * 2 * 4
    assert [v.values for v in variants[:5]] == [
        {"crista.alpha": 1.3, "sulcus.width": 0.1, "seed": s} for s in range(4)] + [
        {"crista.alpha": 1.3, "sulcus.width": 0.14, "seed": 0}]
    assert all(v.params.crista.alpha == v.values["crista.alpha"] and v.params.seed == v.values["seed"]
               for v in variants)
    assert len({v.id for v in variants}) == 24  # the id is the resolved parameters' hash
    assert variants[0].id == variant_id(base.replace(variants[0].values))
    assert parse_seeds("0,5,7") == [0, 5, 7] and parse_seeds("4") == [4]
    assert parse_grid(["mesh.side=16,20x10"]) == [("mesh.side", [16, "20x10"])]


@pytest.mark.parametrize("grid, seeds, message", [
    (["crista.nope=1,2"], None, "'crista.nope' is not a parameter"),
    (["crista.alpha"], None, "is not of the form section.name=v1,v2"),
    (["crista.alpha=1,,2"], None, "has an empty value"),
    (["crista.alpha=9"], None, "--grid crista.alpha=9: crista.alpha = 9.0 is out of range"),
    (["crista.alpha=1", "crista.alpha=2"], None, "is given twice"),
    ([], None, "the sweep is empty"),
    (["crista.alpha=1,2"], "0-999", "more than --max-variants = 1000"),
    ([], "2-1", "is not a rising range"),
    ([], "a-b", "is not of the form A-B"),
    (["seed=5,6"], "0-1", "seed is given twice"),
])
def test_bad_grids_are_one_line_errors_before_anything_runs(grid, seeds, message, tmp_path):
    with pytest.raises(ParamError, match=message.replace("(", r"\(").replace(".", r"\.")) as err:
        sweep(grid=grid, seeds=seeds, out=tmp_path / "s", progress=False)
    assert "\n" not in str(err.value)
    assert not (tmp_path / "s").exists()
    proc = subprocess.run([sys.executable, "-m", "leather_warp", "sweep", *[a for g in grid for a in ("--grid", g)],
                           *(["--seeds", seeds] if seeds else []), "--out", str(tmp_path / "s")],
                          capture_output=True, text=True)
    assert proc.returncode == 2 and len(proc.stderr.strip().splitlines()) == 1 and "Traceback" not in proc.stderr


def test_variants_from_toml_and_csv_files(tmp_path):
    toml = tmp_path / "v.toml"
    toml.write_text('[[variant]]\n"crista.alpha" = 1.3\n\n[[variant]]\ncrista.alpha = 2.7\nsulcus.width = 0.2\n')
    assert read_variants(toml) == [{"crista.alpha": 1.3}, {"crista.alpha": 2.7, "sulcus.width": 0.2}]
    table = tmp_path / "v.csv"
    table.write_text("crista.alpha,color.name\n1.3,tan\n2.7,black\n")
    assert read_variants(table) == [{"crista.alpha": 1.3, "color.name": "tan"},
                                    {"crista.alpha": 2.7, "color.name": "black"}]
    (tmp_path / "bad.csv").write_text("crista.nope\n1\n")
    with pytest.raises(ParamError, match="column 'crista.nope' is not a parameter"):
        read_variants(tmp_path / "bad.csv")
    (tmp_path / "v.txt").write_text("crista.alpha\n1.3\n")  # read as TOML, it said "not valid TOML"
    with pytest.raises(ParamError, match=r"'.*v.txt' is neither a .csv nor a .toml file: allowed"):
        read_variants(tmp_path / "v.txt")
    (tmp_path / "bom.csv").write_text("\ufeffcrista.alpha\n1.3\n", encoding="utf-8")  # Excel's "CSV UTF-8"
    assert read_variants(tmp_path / "bom.csv") == [{"crista.alpha": 1.3}]
    for text, message in [("crista.alpha,crista.alpha\n1.3,1.4\n", "named twice"),
                          ("crista.alpha,sulcus.width\n1.3\n", "line 2 has 1 cell for 2 columns"),
                          ("crista.alpha,sulcus.width\n1.3,\n", "line 2 leaves sulcus.width empty")]:
        (tmp_path / "x.csv").write_text(text)
        with pytest.raises(ParamError, match=message):
            read_variants(tmp_path / "x.csv")


@pytest.mark.parametrize("address, message", [("nonsense", "is not a scheduler address"),
                                              ("http://127.0.0.1:8786", "is not a scheduler address"),
                                              ("tcp://127.0.0.1:abc", "is not a scheduler address"),
                                              ("tls://127.0.0.1:8786", "cannot be used: TypeError: TLS expects")])
def test_a_bad_scheduler_address_is_one_line(address, message, tmp_path):
    proc = subprocess.run([sys.executable, "-m", "leather_warp", "sweep", "--grid", "crista.alpha=1,2", "--set",
                           "mesh.side=16", "--size", "64", "--scheduler", address, "--out", str(tmp_path / "s")],
                          capture_output=True, text=True)
    assert proc.returncode == 2 and message in proc.stderr and len(proc.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "s").exists()  # refused: no empty output folder left behind


def test_a_rerun_with_other_render_samples_renders_again(tmp_path):
    out = tmp_path / "s"
    first = sweep(grid=["crista.alpha=1.3"], overrides=QUICK, out=out, workers=1, render="closeup", spp=2,
                  progress=False)
    again = sweep(grid=["crista.alpha=1.3"], overrides=QUICK, out=out, workers=1, render="closeup", spp=2,
                  progress=False)
    more = sweep(grid=["crista.alpha=1.3"], overrides=QUICK, out=out, workers=1, render="closeup", spp=4,
                 progress=False)
    assert [first[0]["status"], again[0]["status"], more[0]["status"]] == ["done", "skipped", "done"]
    assert json.loads((out / first[0]["id"] / "sweep-record.json").read_text())["renders"] == {"closeup": 4}


def test_a_sweep_on_two_workers_makes_whole_sets_an_index_and_a_contact_sheet(tmp_path):
    out = tmp_path / "sweep"
    # a 96x96 map on a 16x8 domain: each value is fine alone, the combination fails and is recorded
    base = {**QUICK, "maps.size": "96x96"}
    grid = ["crista.alpha=1.3,2.7", "mesh.side=16,16x8"]
    records = sweep(grid=grid, seeds="0-1", overrides=base, out=out, workers=2, progress=False)
    assert len(records) == 8
    failed = [r for r in records if r["status"] == "failed"]
    assert len(failed) == 4 and all(r["mesh.side"] == "16x8" for r in failed)
    assert all(r["error"].startswith("maps.size = 96x96 does not match the aspect") for r in failed)
    done = [r for r in records if r["status"] == "done"]
    assert len(done) == 4
    for r in done:
        params = load_config(out / r["id"] / "params.toml")
        assert params == LeatherParams().replace({**base, "crista.alpha": r["crista.alpha"], "seed": r["seed"]})
        assert r["id"] == variant_id(params) and is_whole_set(out / r["id"], params)
        assert r["steps"] > 0 and r["seconds"] > 0
    rows = _index(out)
    assert [r["id"] for r in rows] == [r["id"] for r in records]
    assert list(rows[0])[:4] == ["id", "crista.alpha", "mesh.side", "seed"]
    assert {r["status"] for r in rows} == {"done", "failed"}
    # the sweep's maps are generate's bytes
    one = done[0]
    again = tmp_path / "again"
    subprocess.run([sys.executable, "-m", "leather_warp", "generate", "--config", str(out / one["id"] / "params.toml"),
                    "--out", str(again)], check=True, capture_output=True)
    assert_same_files(again, out / one["id"], output_files(load_config(again / "params.toml")))
    from PIL import Image

    with Image.open(out / "contact_sheet.png") as sheet:
        # 2 rows (crista.alpha) × 4 columns (mesh.side × seed) of 192-pixel thumbnails and labels
        assert sheet.size == (150 + 4 * 198 + 6, 40 + 2 * 216 + 6)
        cell = sheet.convert("RGB").crop((150, 40, 150 + 192, 40 + 192))
        assert len(np.unique(np.asarray(cell).reshape(-1, 3), axis=0)) > 50  # a picture, not an empty cell
    # a rerun finds everything made: nothing runs, the index says so
    again_records = sweep(grid=grid, seeds="0-1", overrides=base, out=out, workers=2, progress=False)
    assert [r["status"] for r in again_records if r["status"] != "failed"] == ["skipped"] * 4


def test_a_killed_sweep_resumes_without_redoing_finished_variants(tmp_path):
    out = tmp_path / "sweep"
    cmd = [sys.executable, "-m", "leather_warp", "sweep", "--grid", "crista.alpha=1.1,1.5,1.9,2.3,2.7",
           "--grid", "mesh.side=16,24", "--set", "maps.size=256", "--workers", "2", "--out", str(out),
           "--no-progress"]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    deadline = time.monotonic() + 120
    finished: list[Path] = []
    while time.monotonic() < deadline and len(finished) < 2:
        finished = [p for p in out.glob("*/sweep-record.json")] if out.exists() else []
        time.sleep(0.05)
    assert len(finished) >= 2, "no variant finished in time"
    os.killpg(proc.pid, signal.SIGKILL)  # the sweep and its cluster, at once
    proc.wait()
    # a variant killed after its maps but before its record is a whole set too: it is skipped as well
    made = {d.name: (d / "height.exr").stat().st_mtime_ns for d in out.iterdir()
            if (d / "params.toml").is_file() and is_whole_set(d, load_config(d / "params.toml"))}
    assert {p.parent.name for p in out.glob("*/sweep-record.json")} <= set(made)
    assert 2 <= len(made) < 10 and not (out / "index.csv").exists()
    rerun = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert rerun.returncode == 0, rerun.stderr
    rows = _index(out)
    assert len(rows) == 10
    status = {r["id"]: r["status"] for r in rows}
    for vid, mtime in made.items():
        assert status[vid] == "skipped" and (out / vid / "height.exr").stat().st_mtime_ns == mtime
    assert sum(s == "done" for s in status.values()) == 10 - len(made)
    assert all(is_whole_set(out / vid, load_config(out / vid / "params.toml")) for vid in status)


def test_ctrl_c_stops_the_sweep_and_its_cluster(tmp_path):
    out = tmp_path / "sweep"
    proc = subprocess.Popen([sys.executable, "-m", "leather_warp", "sweep", "--grid", "mesh.side=40,48",
                             "--seeds", "0-3", "--workers", "2", "--out", str(out)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True)
    line = proc.stderr.readline()  # the cluster is up
    assert "LocalCluster of 2 workers" in line, line
    time.sleep(1.0)
    os.killpg(proc.pid, signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130 and "interrupted" in err and "Traceback" not in err
    # the index says what is done and what was interrupted; the same command makes the rest
    status = {r["id"]: r["status"] for r in _index(out)}
    assert len(status) == 8 and set(status.values()) <= {"done", "interrupted"} and "interrupted" in status.values()
    assert "lists" in err and "the same command again makes the rest" in err
    deadline = time.monotonic() + 15
    while time.monotonic() < deadline:  # the workers close with the cluster, within seconds
        left = subprocess.run(["pgrep", "-g", str(proc.pid)], capture_output=True, text=True).stdout.split()
        if not left:
            break
        time.sleep(0.2)
    assert left == []  # no worker process left behind


def test_variants_from_a_file_lie_flat_on_the_contact_sheet(tmp_path):
    table = tmp_path / "v.csv"
    table.write_text("crista.alpha,color.name\n1.3,tan\n2.0,black\n2.7,cognac\n")
    records = sweep(variants=table, overrides={"mesh.side": "16x8", "maps.size": "96x48"}, out=tmp_path / "s",
                    workers=1, progress=False)
    assert [r["status"] for r in records] == ["done"] * 3
    from PIL import Image

    with Image.open(tmp_path / "s" / "contact_sheet.png") as sheet:
        # ⌈√3⌉ = 2 to a row: 2 columns, 2 rows (not a 3 × 3 grid with an empty diagonal)
        assert sheet.size == (8 + 2 * 198 + 6, 40 + 2 * (192 + 6 + 52) + 6)
        cell = np.asarray(sheet.convert("RGB"))[40:40 + 192, 8:8 + 192]
        rows_with_picture = np.flatnonzero(np.ptp(cell, axis=(1, 2)) > 40)
        assert 80 < len(rows_with_picture) < 110  # a 2:1 map keeps its aspect: about 96 of 192 rows


def test_the_contact_sheet_finds_the_renders_under_a_relative_folder(tmp_path, monkeypatch):
    """``--out sweep`` (relative, as docs/sweep.md writes it): each cell shows the variant's render."""
    from PIL import Image

    from leather_warp import io
    from leather_warp.sweeps import contact_sheet

    monkeypatch.chdir(tmp_path)
    out = Path("sweep")
    picture = np.random.default_rng(0).integers(0, 255, (64, 64, 3), dtype=np.uint8)
    (out / "v0").mkdir(parents=True)
    io.write_png(out / "v0" / "render_closeup.png", picture)
    sheet = contact_sheet([{"id": "v0", "status": "done", "crista.alpha": 1.3}], out, ["crista.alpha"],
                          out / "contact_sheet.png")
    with Image.open(sheet) as im:
        cell = np.asarray(im.convert("RGB"))[40:40 + 192, 150:150 + 192]
    assert len(np.unique(cell.reshape(-1, 3), axis=0)) > 1000  # the render, not a red "failed" cell


def test_an_interrupt_lists_a_variant_that_finished_but_was_not_collected_as_done(tmp_path, monkeypatch):
    """A Ctrl-C between a worker writing a variant's whole set and the client collecting its
    result: the index says done (the folder is whole), the others interrupted."""
    from leather_warp import sweeps

    def interrupted_run(runnable, records, out_dir, **_):
        first = runnable[0]
        sweeps.run_variant(first.params.to_toml(), str(out_dir / first.id))  # finished on a worker...
        raise KeyboardInterrupt  # ...and Ctrl-C before its result came back

    monkeypatch.setattr(sweeps, "_run_on_dask", interrupted_run)
    with pytest.raises(KeyboardInterrupt):
        sweep(grid=["crista.alpha=1.3,2.7"], overrides=QUICK, out=tmp_path / "s", workers=1, progress=False)
    rows = _index(tmp_path / "s")
    assert [r["status"] for r in rows] == ["done", "interrupted"]
    assert rows[0]["files"] and rows[0]["steps"]


def _sweep_cli(*args, **kw):
    return subprocess.run([sys.executable, "-m", "leather_warp", "sweep", *args], capture_output=True, text=True, **kw)


def test_a_scheduler_address_that_is_not_a_scheduler_is_one_line_at_once(tmp_path):
    """A refused port (Dask's client retried for 20 s first), a port that accepts and stays silent
    (the dashboard's HTTP port: the sweep hung) and an HTTP server that answers (an error from
    inside Dask): one line each, exit 2, no folder."""
    import socket
    import threading
    import time

    with socket.socket() as free:
        free.bind(("127.0.0.1", 0))
        refused = free.getsockname()[1]  # closed again before the sweep tries it
    silent = socket.socket()  # as an HTTP server (the dashboard's port) is: it waits for a request
    silent.bind(("127.0.0.1", 0))
    silent.listen()

    class Talker(threading.Thread):  # an HTTP-speaking service that answers first, as some proxies do
        def __init__(self):
            super().__init__(daemon=True)
            self.sock = socket.socket()
            self.sock.bind(("127.0.0.1", 0))
            self.sock.listen()

        def run(self):
            while True:
                conn, _ = self.sock.accept()
                conn.sendall(b"HTTP/1.1 400 Bad Request\r\n\r\n")
                conn.close()

    talker = Talker()
    talker.start()
    try:
        for port, message in [(refused, "cannot be reached: Connection refused"),
                              (silent.getsockname()[1], "is not a Dask scheduler: it accepted the connection but sent "
                                                        "nothing in 5 s"),
                              (talker.sock.getsockname()[1], "is not a Dask scheduler: an HTTP server answers there")]:
            t = time.monotonic()
            proc = _sweep_cli("--grid", "crista.alpha=1", "--set", "mesh.side=16", "--size", "64", "--scheduler",
                              f"tcp://127.0.0.1:{port}", "--out", str(tmp_path / "s"), timeout=60)
            assert proc.returncode == 2 and message in proc.stderr, proc.stderr
            assert len(proc.stderr.strip().splitlines()) == 1 and time.monotonic() - t < 15
            assert not (tmp_path / "s").exists()
    finally:
        silent.close()


def test_a_scheduler_that_goes_away_mid_sweep_leaves_an_index_and_one_line(tmp_path):
    """A real scheduler and worker started with the dask command, the scheduler killed while the
    sweep runs: before, a traceback (KeyError 'workers') and no index.csv."""
    import signal
    import socket
    import time

    with socket.socket() as free:
        free.bind(("127.0.0.1", 0))
        port = free.getsockname()[1]
    env = dict(os.environ, PYTHONPATH=str(Path(__file__).resolve().parents[1]), LEATHER_WARP_CACHE="off")
    scheduler = subprocess.Popen(["dask", "scheduler", "--port", str(port), "--dashboard-address", ":0"],
                                 stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=env, cwd=tmp_path)
    worker = None
    try:
        address = f"tcp://127.0.0.1:{port}"
        for _ in range(100):  # until it listens
            try:
                socket.create_connection(("127.0.0.1", port), timeout=1).close()
                break
            except OSError:
                time.sleep(0.2)
        worker = subprocess.Popen(["dask", "worker", address, "--nthreads", "1"], stdout=subprocess.DEVNULL,
                                  stderr=subprocess.DEVNULL, env=env, cwd=tmp_path)
        out = tmp_path / "s"
        sweep_proc = subprocess.Popen([sys.executable, "-m", "leather_warp", "sweep", "--grid", "crista.alpha=1.5",
                                       "--seeds", "0-11", "--set", "mesh.side=24", "--size", "64", "--scheduler",
                                       address, "--out", str(out), "--no-progress"], stdout=subprocess.PIPE,
                                      stderr=subprocess.PIPE, text=True, env=env)
        for _ in range(600):  # the first variant made
            if len([p for p in out.glob("*/params.toml")]) >= 1 or sweep_proc.poll() is not None:
                break
            time.sleep(0.1)
        scheduler.send_signal(signal.SIGKILL)
        stdout, stderr = sweep_proc.communicate(timeout=120)
        if sweep_proc.returncode == 0:
            pytest.skip("the sweep finished before the scheduler was killed")
        assert sweep_proc.returncode == 1 and "Traceback" not in stderr, stderr
        lines = stderr.strip().splitlines()
        assert lines[-1] == f"leather-warp: error: --scheduler = '{address}' went away during the sweep", stderr
        assert "sweep: stopped, the scheduler went away; " in lines[-2]
        rows = (out / "index.csv").read_text().splitlines()
        assert len(rows) == 13 and any(",done," in r for r in rows) and any(",interrupted," in r for r in rows)
    finally:
        for p in (worker, scheduler):
            if p is not None and p.poll() is None:
                p.kill()
                p.wait(timeout=20)
