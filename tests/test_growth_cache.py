"""The disk cache of grown meshes (leather_warp.growth_cache): a cached growth makes the same
bytes as a simulated one, the key follows exactly what decides the growth, and a damaged file or
an unwritable folder never stops a run."""

import os
import subprocess
import sys

import numpy as np
import pytest

from leather_warp import cli, growth_cache
from leather_warp.generate import generate_outputs, output_files
from leather_warp.params import LeatherParams
from same_files import assert_same_files

P = LeatherParams().replace({"mesh.side": 16, "maps.size": 64, "crease.depth": 0.05, "crease.scale": 2.0})


@pytest.fixture
def cache(tmp_path, monkeypatch):
    folder = tmp_path / "cache"
    monkeypatch.setenv("LEATHER_WARP_CACHE", "on")
    monkeypatch.setenv("LEATHER_WARP_CACHE_DIR", str(folder))
    return folder


def test_a_cached_growth_writes_the_bytes_of_a_simulated_one(cache, tmp_path, monkeypatch):
    first, _ = generate_outputs(P, tmp_path / "a", progress=False)
    meshes = [f for f in cache.glob("*.npz") if not f.name.startswith(("delaunay-", "initial-"))]
    assert not first.cached and len(meshes) == 2  # the fine mesh and the crease network's
    second, _ = generate_outputs(P, tmp_path / "b", progress=False)
    assert second.cached and second.steps == first.steps and second.residual == first.residual
    assert np.array_equal(second.mesh.points, first.mesh.points)
    monkeypatch.setenv("LEATHER_WARP_CACHE", "off")
    fresh, _ = generate_outputs(P, tmp_path / "c", progress=False)
    assert not fresh.cached and np.array_equal(fresh.mesh.points, first.mesh.points)
    assert_same_files(tmp_path / "a", tmp_path / "b", output_files(P))
    assert_same_files(tmp_path / "a", tmp_path / "c", output_files(P))


def test_a_cached_run_declares_no_growth_kernels(cache, tmp_path):
    """A run whose growth comes from the cache does not import the growth's kernels (declaring
    them parses their source: 20-40 ms of the command's start-up), nor the XML module that would
    bring in urllib, http and ssl; the first run, which grows, imports the kernels."""
    code = ("import sys; from leather_warp.generate import generate_outputs; from leather_warp.params import LeatherParams; "
            "P = LeatherParams().replace({'mesh.side': 16, 'maps.size': 64}); "
            "g, _ = generate_outputs(P, sys.argv[1], progress=False); "
            "print(g.cached, 'leather_warp.material' in sys.modules, sorted(m for m in "
            "('leather_warp.kernels.mass_spring', 'xml.sax.saxutils') if m in sys.modules))")
    env = {**os.environ, "LEATHER_WARP_CACHE": "on", "LEATHER_WARP_CACHE_DIR": str(cache)}
    runs = [subprocess.run([sys.executable, "-c", code, str(tmp_path / name)], capture_output=True, text=True,
                           env=env, check=True).stdout.strip().splitlines()[-1] for name in ("a", "b")]
    assert runs == ["False True ['leather_warp.kernels.mass_spring']", "True True []"]


def test_the_code_fingerprint_covers_every_kernel_module_the_growth_uses():
    """A kernel module imported by a source of the fingerprint (directly or through another)
    decides the grown mesh too, so an edit to it must change the cache key."""
    import ast
    from pathlib import Path

    package = Path(growth_cache.__file__).parent
    seen, todo = set(), list(growth_cache._CODE)
    while todo:
        name = todo.pop()
        if name in seen:
            continue
        seen.add(name)
        here = Path(name).parent
        for node in ast.walk(ast.parse((package / name).read_text())):
            if isinstance(node, ast.ImportFrom) and node.level >= 1:
                base = here
                for _ in range(node.level - 1):
                    base = base.parent
                target = base.joinpath(*node.module.split(".")) if node.module else base
                candidates = [target / f"{a.name}.py" for a in node.names]
                if node.module:
                    candidates.append(target.with_suffix(".py"))
                for c in candidates:
                    if c.parts and c.parts[0] == "kernels" and (package / c).is_file():
                        todo.append(c.as_posix())
    kernel_sources = {n for n in seen if n.startswith("kernels/")}
    assert "kernels/_plane.py" in kernel_sources
    assert kernel_sources <= set(growth_cache._CODE)


def test_the_key_follows_what_decides_the_growth(cache, monkeypatch):
    from leather_warp.growth_cache import growth_key
    import warp as wp

    cpu = wp.get_device("cpu")
    key = growth_key(P, mesh="fine", device=cpu)
    same = [{"crista.alpha": 1.5}, {"maps.size": 128}, {"sulcus.depth": 0.2}, {"color.name": "black"},
            {"dent.count": 3}]
    other = [{"seed": 1}, {"mesh.side": 18}, {"mesh.kind": "lattice"}, {"growth.gain": 0.05},
             {"growth.tolerance": 2e-4}, {"grain.amount": 0.3}]
    assert all(growth_key(P.replace(o), mesh="fine", device=cpu) == key for o in same)
    assert len({growth_key(P.replace(o), mesh="fine", device=cpu) for o in other} | {key}) == len(other) + 1
    assert growth_key(P, mesh="crease 8", device=cpu) != key
    monkeypatch.setattr(growth_cache, "code_fingerprint", lambda: "another version of the code")
    assert growth_key(P, mesh="fine", device=cpu) != key


def test_the_counts_of_a_growth_come_back_from_the_cache(cache):
    """Steps, FIRE's part and the damped steps after a stall come back as stored; a file of the
    three counts before those damped steps counts as absent, not as a crash."""
    from leather_warp.growth import GrowthResult
    from leather_warp.mesh import build_mesh

    mesh = build_mesh(8, rng=0)
    stored = GrowthResult(mesh=mesh, steps=1120, residual=5e-5, converged=True, fire_steps=70, damped_steps=50,
                          seconds=1.5)
    growth_cache.store("k" * 32, mesh, stored)
    initial, got = growth_cache.load("k" * 32)
    assert (got.steps, got.fire_steps, got.damped_steps, got.converged, got.cached) == (1120, 70, 50, True, True)
    assert got.residual == 5e-5 and np.array_equal(initial.points, mesh.points)
    with np.load(cache / f"{'k' * 32}.npz") as f:
        arrays = dict(f)
    arrays["counts"] = arrays["counts"][:3]
    arrays[growth_cache._NAME] = np.array("o" * 32)  # the file's own name, as the cache writes it
    np.savez(cache / f"{'o' * 32}.npz", **arrays)
    assert growth_cache.load("o" * 32) is None
    arrays["counts"] = np.array([1120, 70, 1, 50], np.int64)
    np.savez(cache / f"{'o' * 32}.npz", **arrays)
    assert growth_cache.load("o" * 32)[1].damped_steps == 50  # the same file with the four counts reads


def test_a_file_under_another_keys_name_is_not_taken_for_it(cache, tmp_path):
    """A cache file copied onto another key's name (seed 21's growth as seed 20's) was read as
    that key's: maps of seed 21 beside a params.toml of seed 20. Each file holds its own name."""
    from leather_warp.growth_cache import growth_key
    import warp as wp

    cpu = wp.get_device("cpu")
    a, b = P.replace({"seed": 20}), P.replace({"seed": 21})
    generate_outputs(b, tmp_path / "b", progress=False)
    key_a, key_b = (growth_key(p, mesh="fine", device=cpu) for p in (a, b))
    (cache / f"{key_a}.npz").write_bytes((cache / f"{key_b}.npz").read_bytes())
    got, _ = generate_outputs(a, tmp_path / "a", progress=False)
    assert not got.cached


def test_a_damaged_file_is_simulated_again_and_replaced(cache, tmp_path):
    first, _ = generate_outputs(P, tmp_path / "a", progress=False)
    for f in cache.glob("*.npz"):
        f.write_bytes(f.read_bytes()[:100])  # cut short, as by a full disk
    again, _ = generate_outputs(P, tmp_path / "b", progress=False)
    assert not again.cached and np.array_equal(again.mesh.points, first.mesh.points)
    third, _ = generate_outputs(P, tmp_path / "c", progress=False)
    assert third.cached
    assert_same_files(tmp_path / "a", tmp_path / "c", output_files(P))


def test_an_unwritable_cache_folder_does_not_stop_a_run(tmp_path, monkeypatch):
    blocker = tmp_path / "not-a-folder"
    blocker.write_text("a file where the cache folder would be")
    monkeypatch.setenv("LEATHER_WARP_CACHE", "on")
    monkeypatch.setenv("LEATHER_WARP_CACHE_DIR", str(blocker / "growth"))
    grown, paths = generate_outputs(P, tmp_path / "out", progress=False)
    assert not grown.cached and all(p.is_file() for p in paths.values())


def test_the_cli_says_when_the_growth_came_from_the_cache(cache, tmp_path, capsys):
    args = ["generate", "--side", "16", "--size", "64", "--no-progress"]
    assert cli.main(args + ["--out", str(tmp_path / "a")]) == 0
    assert "from the growth cache" not in capsys.readouterr().out
    assert cli.main(args + ["--out", str(tmp_path / "b")]) == 0
    out = capsys.readouterr().out
    assert "from the growth cache: LEATHER_WARP_CACHE=off to simulate" in out and out.count("\n") == 2


def test_the_sites_delaunay_graph_is_kept_and_read_back(cache, tmp_path, monkeypatch):
    """The material's site graph is computed once for the same sites; read back it is the same
    CSR, and a damaged file is computed again."""
    from leather_warp import pbr

    calls = []
    real = pbr._delaunay_neighbours
    monkeypatch.setattr(pbr, "_delaunay_neighbours", lambda *a: calls.append(1) or real(*a))
    sites = np.random.default_rng(5).uniform(0.0, 10.0, size=(50, 2))
    first = pbr._site_neighbours(sites, (10.0, 10.0))
    files = list(cache.glob("delaunay-*.npz"))
    assert len(calls) == 1 and len(files) == 1
    again = pbr._site_neighbours(sites, (10.0, 10.0))
    assert len(calls) == 1 and all(np.array_equal(a, b) and a.dtype == b.dtype for a, b in zip(first, again))
    pbr._site_neighbours(sites, (0.0, 0.0))  # another period: another graph
    pbr._site_neighbours(sites[:-1], (10.0, 10.0))  # other sites: another graph
    assert len(calls) == 3 and len(list(cache.glob("delaunay-*.npz"))) == 3
    files[0].write_bytes(files[0].read_bytes()[:60])
    third = pbr._site_neighbours(sites, (10.0, 10.0))
    assert len(calls) == 4 and all(np.array_equal(a, b) for a, b in zip(first, third))
    np.savez(files[0], start=first[0], neighbours=first[1] + 1000)  # neighbours out of range: rejected
    pbr._site_neighbours(sites, (10.0, 10.0))
    assert len(calls) == 5


def test_the_initial_random_mesh_is_kept_and_read_back_bit_for_bit(cache, monkeypatch):
    """A random initial mesh is relaxed once for its seed and mesh parameters: a growth with other
    growth parameters reads it back, the same arrays and dtypes as a fresh build; another seed or
    another relaxation is another file; a damaged file is built again; the lattice is not cached."""
    import dataclasses

    from leather_warp import mesh
    from leather_warp.generate import initial_mesh

    calls = []
    real = mesh.lloyd_relax
    monkeypatch.setattr(mesh, "lloyd_relax", lambda *a: calls.append(1) or real(*a))
    p = LeatherParams().replace({"mesh.side": 16})
    first = initial_mesh(p)
    files = list(cache.glob("initial-*.npz"))
    assert len(calls) == 1 and len(files) == 1
    again = initial_mesh(p.replace({"growth.gain": 0.03, "crista.alpha": 1.5}))
    assert len(calls) == 1
    monkeypatch.setenv("LEATHER_WARP_CACHE", "off")
    fresh = initial_mesh(p)
    monkeypatch.setenv("LEATHER_WARP_CACHE", "on")
    assert len(calls) == 2
    for f in dataclasses.fields(fresh):
        a, b = getattr(again, f.name), getattr(fresh, f.name)
        assert np.array_equal(a, b) and np.asarray(a).dtype == np.asarray(b).dtype, f.name
    initial_mesh(p.replace({"seed": 1}))
    initial_mesh(p.replace({"mesh.relax": 3}))
    assert len(calls) == 4 and len(list(cache.glob("initial-*.npz"))) == 3
    files[0].write_bytes(files[0].read_bytes()[:60])
    third = initial_mesh(p)
    assert len(calls) == 5 and np.array_equal(third.points, first.points)
    initial_mesh(p.replace({"mesh.kind": "lattice"}))
    assert len(list(cache.glob("initial-*.npz"))) == 3


def test_the_folder_stays_under_its_limit_and_the_least_recently_used_go_first(cache, monkeypatch):
    """With ``LEATHER_WARP_CACHE_MAX`` the files used longest ago are removed after a write (a read
    counts as a use); the file just written stays even when it alone is over the limit."""
    import os

    block = np.zeros(25_000, np.float64)  # 200 kB a file
    monkeypatch.setenv(growth_cache.MAX_ENV, "650K")
    for i, key in enumerate("abc"):
        growth_cache.cached_arrays("test", key, lambda: {"x": block})
        os.utime(cache / f"test-{key}.npz", ns=(10**18 + i, 10**18 + i))  # a, b, c: oldest to newest
    assert growth_cache._read("test-a") is not None  # a read: now the most recently used
    growth_cache.cached_arrays("test", "d", lambda: {"x": block})  # 4 files > 650 kB: the oldest, b, goes
    assert sorted(p.name for p in cache.glob("test-*.npz")) == ["test-a.npz", "test-c.npz", "test-d.npz"]
    monkeypatch.setenv(growth_cache.MAX_ENV, "1")
    growth_cache.cached_arrays("test", "e", lambda: {"x": block})
    assert sorted(p.name for p in cache.glob("*.npz")) == ["test-e.npz"]
    monkeypatch.setenv(growth_cache.MAX_ENV, "unlimited")
    for key in "fgh":
        growth_cache.cached_arrays("test", key, lambda: {"x": block})
    assert len(list(cache.glob("*.npz"))) == 4


@pytest.mark.parametrize("value, limit", [("", growth_cache.DEFAULT_MAX_BYTES), ("2G", 2 * 2**30), ("500m", 500 * 2**20),
                                          ("1024", 1024), ("1.5KiB", 1536), ("unlimited", None)])
def test_the_limit_reads_bytes_and_units(value, limit, monkeypatch):
    monkeypatch.setenv(growth_cache.MAX_ENV, value)
    assert growth_cache.cache_limit() == limit


@pytest.mark.parametrize("value", ["abc", "-1G", "12kk", "nan", "inf2"])
def test_a_bad_limit_is_one_line_and_exit_2_before_the_growth(value, cache, tmp_path, monkeypatch, capsys):
    monkeypatch.setenv(growth_cache.MAX_ENV, value)
    rc = cli.main(["generate", "--quick", "--out", str(tmp_path / "o"), "--no-progress"])
    err = capsys.readouterr().err.strip()
    assert rc == 2 and len(err.splitlines()) == 1 and f"LEATHER_WARP_CACHE_MAX = {value!r} is not a size" in err, err
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("name, value, expect", [
    ("LEATHER_WARP_CACHE", "maybe", "LEATHER_WARP_CACHE = 'maybe' is not on or off"),
    ("LEATHER_WARP_THREADS", "abc", "LEATHER_WARP_THREADS = 'abc' is not a thread count"),
    ("LEATHER_WARP_THREADS", "0", "LEATHER_WARP_THREADS = '0' is not a thread count"),
])
def test_a_bad_switch_in_the_environment_is_one_line(name, value, expect, cache, tmp_path, monkeypatch, capsys):
    monkeypatch.setenv(name, value)
    rc = cli.main(["generate", "--quick", "--out", str(tmp_path / "o"), "--no-progress"])
    err = capsys.readouterr().err.strip()
    assert rc == 2 and len(err.splitlines()) == 1 and expect in err, err
    assert not (tmp_path / "o").exists()


def test_a_file_that_cannot_be_removed_does_not_stop_the_eviction(cache, monkeypatch):
    import os

    block = np.zeros(25_000, np.float64)  # 200 kB a file
    monkeypatch.setenv(growth_cache.MAX_ENV, "unlimited")
    for i, key in enumerate("abc"):
        growth_cache.cached_arrays("test", key, lambda: {"x": block})
        os.utime(cache / f"test-{key}.npz", ns=(10**18 + i, 10**18 + i))
    monkeypatch.setenv(growth_cache.MAX_ENV, "450K")
    real_unlink = os.unlink

    def refuse_a(path, *args, **kwargs):
        if str(path).endswith("test-a.npz"):
            raise PermissionError(13, "Permission denied", str(path))
        return real_unlink(path, *args, **kwargs)

    monkeypatch.setattr(growth_cache.os, "unlink", refuse_a)
    growth_cache.cached_arrays("test", "d", lambda: {"x": block})  # a stays; b and c go instead
    assert sorted(p.name for p in cache.glob("test-*.npz")) == ["test-a.npz", "test-d.npz"]


def test_a_killed_writers_temporary_file_goes_after_a_day(cache, monkeypatch):
    import os

    cache.mkdir(parents=True, exist_ok=True)
    old, fresh = cache / ".test-x.abc.npz", cache / ".test-y.def.npz"
    for f in (old, fresh):
        f.write_bytes(b"half")
    os.utime(old, (0, 0))
    growth_cache.cached_arrays("test", "z", lambda: {"x": np.zeros(3)})
    assert not old.exists() and fresh.exists()


def _field(path, flip: bool) -> None:
    from PIL import Image

    ramp = np.tile(np.linspace(0, 255, 32).astype(np.uint8), (32, 1))
    Image.fromarray(ramp.T if flip else ramp, "L").save(path)


def test_a_grain_field_is_keyed_by_its_bytes_and_found_wherever_params_toml_is_read(cache, tmp_path, monkeypatch,
                                                                                      capsys):
    """A relative grain.field: by --set, relative to the current folder; in a config file, to the
    file's folder. params.toml names it absolutely, and the cache keys on the image's bytes."""
    from leather_warp.params import load_config

    here, elsewhere = tmp_path / "here", tmp_path / "elsewhere"
    here.mkdir()
    elsewhere.mkdir()
    _field(here / "field.png", flip=False)
    argv = ["generate", "--quick", "--no-progress", "--set", "grain.amount=0.6", "--set", "grain.field=field.png"]
    monkeypatch.chdir(here)
    assert cli.main(argv + ["--out", str(tmp_path / "a")]) == 0
    written = load_config(tmp_path / "a" / "params.toml").grain.field
    assert written == str(here / "field.png")
    _field(here / "field.png", flip=True)  # another image under the same name: grown anew
    capsys.readouterr()
    assert cli.main(argv + ["--out", str(tmp_path / "b")]) == 0
    assert "from the growth cache" not in capsys.readouterr().out
    assert (tmp_path / "a" / "height.exr").read_bytes() != (tmp_path / "b" / "height.exr").read_bytes()
    monkeypatch.chdir(elsewhere)  # the folder's params.toml still finds its image, and remakes its bytes
    assert cli.main(["generate", "--config", str(tmp_path / "b" / "params.toml"), "--no-progress",
                     "--out", str(tmp_path / "b2")]) == 0
    assert_same_files(tmp_path / "b", tmp_path / "b2", ["height.exr", "normal.png"])
    (here / "cfg.toml").write_text('[grain]\namount = 0.6\nfield = "field.png"\n[mesh]\nside = 16\n[maps]\nsize = 128\n')
    assert cli.main(["generate", "--config", str(here / "cfg.toml"), "--no-progress", "--out", str(tmp_path / "c")]) == 0
    assert load_config(tmp_path / "c" / "params.toml").grain.field == str(here / "field.png")
