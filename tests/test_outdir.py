"""The output folder changes as one set: staged, swapped in whole, locked; failures, kills and
interrupts leave the previous set as it was (leather_warp.outdir, the CLI's exit codes)."""

import contextlib
import errno
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from leather_warp import outdir
from leather_warp.cli import main
from leather_warp.generate import OUTPUT_FILES
from leather_warp.outdir import OutputBusy, exchange, folder_lock, output_set
from same_files import differences, digest

ROOT = Path(__file__).resolve().parent.parent


def _set(folder: Path) -> dict[str, str]:
    """File name → SHA-1 of everything in ``folder`` (hidden files included)."""
    return digest(folder)


def _differences(folder: Path, root: Path) -> str:
    """For an assertion message: how the files of ``folder`` differ from the reference sets
    ``root/s1`` and ``root/s2`` (:func:`same_files.differences`)."""
    return " | ".join(f"vs s{seed}: {differences(folder, root / f's{seed}') or 'the same'}" for seed in (1, 2))


def _leftovers(folder: Path) -> list[str]:
    """Hidden staging or set-aside folders beside ``folder``."""
    return sorted(p.name for p in folder.parent.iterdir() if p.name.startswith(f".{folder.name}.")
                  and not p.name.endswith(".lock"))


# -- the mechanism ------------------------------------------------------------------------------
def test_a_new_set_replaces_the_files_it_makes_and_keeps_the_others(tmp_path):
    out = tmp_path / "out"
    with output_set(out) as stage:
        assert stage.parent == tmp_path and not out.exists()
        (stage / "a.txt").write_text("old a")
        (stage / "b.txt").write_text("old b")
    (out / "render.png").write_text("the user's render")
    with output_set(out) as stage:
        (stage / "a.txt").write_text("new a")
    assert _set(out).keys() == {"a.txt", "b.txt", "render.png"}  # what the run does not make stays
    assert (out / "a.txt").read_text() == "new a" and (out / "b.txt").read_text() == "old b"
    assert (out / "render.png").read_text() == "the user's render"
    assert _leftovers(out) == []


def test_files_of_the_old_set_that_the_new_one_leaves_out_go(tmp_path):
    """A set without the material (maps.material = false) after one with it: the old set's
    basecolor.png and material.gltf do not stay beside a params.toml that would not make them."""
    out = tmp_path / "out"
    with output_set(out) as stage:
        for name in OUTPUT_FILES:
            (stage / name).write_text(f"old {name}")
    (out / "render.png").write_text("the user's render")
    (out / "notes.txt").write_text("mine")
    relief = ("height.exr", "height.png", "normal.png", "cavity.png", "preview.png", "params.toml")
    with output_set(out, OUTPUT_FILES) as stage:
        for name in relief:
            (stage / name).write_text(f"new {name}")
    assert _set(out).keys() == {*relief, "render.png", "notes.txt"}
    assert {(out / n).read_text() for n in relief} == {f"new {n}" for n in relief}
    with output_set(out) as stage:  # a caller whose set owns no names (the default) keeps everything
        (stage / "height.png").write_text("x")
    assert _set(out).keys() == {*relief, "render.png", "notes.txt"} and (out / "params.toml").exists()


def test_generate_without_the_material_after_one_with_it_leaves_only_its_own_set(tmp_path):
    out = tmp_path / "out"
    assert main(["generate", "--quick", "--out", str(out), "--no-progress"]) == 0
    assert (out / "basecolor.png").exists() and (out / "material.gltf").exists()
    assert main(["generate", "--quick", "--out", str(out), "--no-progress", "--set",
                 "maps.normal_convention=directx"]) == 0
    assert not (out / "material.gltf").exists() and (out / "material.mtlx").exists()  # glTF cannot say DirectX
    assert main(["generate", "--quick", "--out", str(out), "--no-progress", "--set", "maps.material=false"]) == 0
    assert sorted(p.name for p in out.iterdir()) == sorted(
        ["height.exr", "height.png", "normal.png", "cavity.png", "preview.png", "params.toml"])


def test_a_failure_leaves_the_old_set_and_no_staging(tmp_path):
    out = tmp_path / "out"
    with output_set(out) as stage:
        (stage / "a.txt").write_text("old")
    before = _set(out)
    for error in (OSError(errno.ENOSPC, "No space left on device"), KeyboardInterrupt()):
        with pytest.raises(type(error)):
            with output_set(out) as stage:
                (stage / "a.txt").write_text("half")
                raise error
        assert _set(out) == before and _leftovers(out) == []


def test_a_second_writer_is_refused_while_the_first_holds_the_lock(tmp_path):
    out = tmp_path / "out"
    with folder_lock(out):
        with pytest.raises(OutputBusy, match="being written by another leather-warp run"):
            with output_set(out):
                pass
    with output_set(out) as stage:  # free again
        (stage / "a.txt").write_text("x")
    assert (out / "a.txt").exists()


def test_one_folder_named_two_ways_has_one_lock_and_no_lock_file_stays(tmp_path, monkeypatch):
    out = tmp_path / "out"
    (tmp_path / "sub").mkdir()
    with folder_lock(out) as lock:
        assert lock == tmp_path / ".out.lock" and lock.is_file()
        for other in (tmp_path / "sub" / ".." / "out", tmp_path / "." / "out"):
            with pytest.raises(OutputBusy):
                with folder_lock(other):
                    pass
    assert not lock.exists()  # removed when let go
    monkeypatch.chdir(tmp_path / "sub")
    with folder_lock(".."):  # the folder above: its lock beside it, not "....lock" here
        assert (tmp_path.parent / f".{tmp_path.name}.lock").is_file()
    assert list((tmp_path / "sub").iterdir()) == []


def test_a_lock_file_removed_under_a_run_is_taken_again(tmp_path, monkeypatch):
    """The lock file is removed by the run that lets it go; a run that opened it just before and
    then locks the removed file notices (its path names another file, or none) and locks anew."""
    out = tmp_path / "out"
    real_stat = os.stat
    calls = []

    def stat_once_elsewhere(path, *a, **k):
        st = real_stat(path, *a, **k)
        if str(path).endswith(".out.lock") and not calls:
            calls.append(path)
            raise FileNotFoundError(path)  # as if the holder before had just removed it
        return st

    real_open = os.open
    opened = []

    def counting_open(path, *a, **k):
        if str(path).endswith(".out.lock"):
            opened.append(path)
        return real_open(path, *a, **k)

    monkeypatch.setattr(outdir.os, "stat", stat_once_elsewhere)
    monkeypatch.setattr(outdir.os, "open", counting_open)
    with folder_lock(out) as lock:
        assert calls and lock.is_file()
        assert len(opened) == 2  # locked, found the path naming another file, locked again
        with pytest.raises(OutputBusy):
            with folder_lock(out):
                pass
    assert not lock.exists()


def test_the_folder_the_shell_is_in_is_not_an_output_folder(tmp_path, monkeypatch, capsys):
    """Swapping the current folder (or one above it) would leave the shell in the removed old one:
    one line, exit 2, nothing written."""
    (tmp_path / "mine.txt").write_text("mine")
    (tmp_path / "sub").mkdir()
    for cwd, out, hint in ((tmp_path, ".", "--out out"), (tmp_path, str(tmp_path), "--out out"),
                           (tmp_path / "sub", "..", "--out ../out")):
        monkeypatch.chdir(cwd)
        rc = main(["generate", "--quick", "--out", out, "--no-progress"])
        err = capsys.readouterr().err.strip()
        assert rc == 2 and len(err.splitlines()) == 1 and "current" in err and hint in err, err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["mine.txt", "sub"]
    assert list((tmp_path / "sub").iterdir()) == []
    with pytest.raises(outdir.OutputHoldsCwd):
        with output_set(tmp_path / "sub" / ".."):
            pass


def test_what_killed_runs_left_behind_is_cleared_or_put_back(tmp_path):
    out = tmp_path / "out"
    # a killed run's staging folder, and a set left aside by a killed fallback swap
    (tmp_path / ".out.staging-99999").mkdir()
    (tmp_path / ".out.staging-99999" / "junk").write_text("half")
    aside = tmp_path / ".out.previous-99998"
    aside.mkdir()
    (aside / "a.txt").write_text("old")
    with output_set(out):
        assert (out / "a.txt").read_text() == "old"  # put back before anything else
    assert _leftovers(out) == [] and (out / "a.txt").read_text() == "old"


@contextlib.contextmanager
def _tmpfs(path: Path, *options: str):
    """A small tmpfs mounted at ``path`` (made if needed) while the block runs; the test is
    skipped where this process may not mount (not root, a container without the capability)."""
    path.mkdir(parents=True, exist_ok=True)
    opts = ",".join(("size=4m", *options))
    done = subprocess.run(["mount", "-t", "tmpfs", "-o", opts, "tmpfs", str(path)], capture_output=True)
    if done.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here: {done.stderr.decode(errors='replace').strip()}")
    try:
        yield path
    finally:
        subprocess.run(["umount", "-l", str(path)], check=False)


def test_a_folder_with_a_mount_inside_is_refused_and_the_mount_keeps_its_files(tmp_path):
    """A mounted share inside the output folder was copied into the new set and emptied with the
    old one (the exit line even said 'the output is unchanged'); it is refused before any work."""
    out = tmp_path / "out"
    with output_set(out) as stage:
        (stage / "a.txt").write_text("old")
    with _tmpfs(out / "share"):
        (out / "share" / "asset.txt").write_text("the share's file")
        with pytest.raises(outdir.OutputRefused, match=r"holds a mount point \(share\)"):
            with output_set(out) as stage:
                (stage / "a.txt").write_text("new")
        assert (out / "share" / "asset.txt").read_text() == "the share's file"
        assert (out / "a.txt").read_text() == "old" and _leftovers(out) == []
        code = main(["generate", "--quick", "--out", str(out), "--no-progress"])
        assert code == 2 and (out / "share" / "asset.txt").is_file()


def test_a_bind_mount_of_the_same_disk_inside_the_folder_is_refused(tmp_path):
    """A bind mount has the st_dev of its disk: only the mount table shows it."""
    out, src = tmp_path / "out", tmp_path / "src"
    with output_set(out) as stage:
        (stage / "a.txt").write_text("old")
    src.mkdir()
    (src / "asset.txt").write_text("the share's file")
    (out / "share").mkdir()
    if subprocess.run(["mount", "--bind", str(src), str(out / "share")], capture_output=True).returncode != 0:
        pytest.skip("cannot bind-mount here")
    try:
        with pytest.raises(outdir.OutputRefused, match=r"holds a mount point \(share\)"):
            with output_set(out):
                pass
    finally:
        subprocess.run(["umount", "-l", str(out / "share")], check=False)
    assert (src / "asset.txt").read_text() == "the share's file" and _leftovers(out) == []


def test_a_folder_above_the_home_folder_is_refused(tmp_path, monkeypatch):
    home = tmp_path / "users" / "me"
    home.mkdir(parents=True)
    monkeypatch.setenv("HOME", str(home))
    with pytest.raises(outdir.OutputRefused, match="is a folder above your home folder"):
        outdir.check_target(tmp_path / "users")


def test_a_fallback_swap_that_fails_between_its_renames_puts_the_old_set_back(tmp_path, monkeypatch):
    out = tmp_path / "out"
    with output_set(out) as stage:
        (stage / "a.txt").write_text("old")
    monkeypatch.setattr(outdir, "exchange", lambda a, b: False)
    real, calls = os.rename, []

    def failing_second(src, dst):
        calls.append(src)
        if len(calls) == 2:
            raise OSError(errno.EIO, "I/O error")
        return real(src, dst)

    monkeypatch.setattr(outdir.os, "rename", failing_second)
    with pytest.raises(OSError):
        with output_set(out) as stage:
            (stage / "a.txt").write_text("new")
    monkeypatch.setattr(outdir.os, "rename", real)
    assert (out / "a.txt").read_text() == "old" and _leftovers(out) == []


def test_a_mount_point_is_refused_as_the_output_folder_before_any_work(tmp_path, capsys):
    with _tmpfs(tmp_path / "mp") as mp:
        assert main(["generate", "--quick", "--out", str(mp), "--no-progress"]) == 2
        err = capsys.readouterr().err.strip()
        assert err.count("\n") == 0 and "is a mount point" in err and "--out" in err and list(mp.iterdir()) == []


def test_a_folder_beside_which_nothing_can_be_made_is_refused_before_any_work(tmp_path, capsys):
    """The lock and the staging folder go beside --out: an immutable parent (which root's
    permission checks do not show) was found only after the growth, exit 1."""
    parent = tmp_path / "parent"
    (parent / "out").mkdir(parents=True)
    if subprocess.run(["chattr", "+i", str(parent)], capture_output=True).returncode != 0:
        pytest.skip("chattr +i is not available here")
    try:
        assert main(["generate", "--quick", "--out", str(parent / "out"), "--no-progress"]) == 2
    finally:
        subprocess.run(["chattr", "-i", str(parent)], check=True)
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "takes no new entries" in err and "--out" in err, err


def test_the_new_set_keeps_the_folders_mode_group_and_extended_attributes(tmp_path):
    """A shared folder's set-group-ID bit, group and ACL (an extended attribute) were reset to a
    fresh folder's on every run."""
    out = tmp_path / "out"
    with output_set(out) as stage:
        (stage / "a.txt").write_text("old")
    gid = 1 if os.geteuid() == 0 else os.getgid()  # root: another group (daemon)
    os.chown(out, -1, gid)
    os.chmod(out, 0o2770)
    try:
        os.setxattr(out, "user.leather_warp_test", b"kept")
        xattr = True
    except OSError:  # a file system without user attributes
        xattr = False
    with output_set(out) as stage:
        (stage / "a.txt").write_text("new")
        assert os.stat(stage / "a.txt").st_gid == gid  # set-group-ID: new files get the folder's group
    st = os.stat(out)
    assert (out / "a.txt").read_text() == "new"
    assert st.st_mode & 0o7777 == 0o2770 and st.st_gid == gid
    if xattr:
        assert os.getxattr(out, "user.leather_warp_test") == b"kept"


def test_the_home_folder_is_refused_as_an_output_folder(tmp_path, monkeypatch, capsys):
    """``--out ~`` replaced the whole home folder with a hard-linked copy."""
    home = tmp_path / "home"
    home.mkdir()
    (home / ".profile").write_text("x")
    monkeypatch.setenv("HOME", str(home))
    assert main(["generate", "--quick", "--out", str(home), "--no-progress"]) == 2
    err = capsys.readouterr().err.strip()
    assert "is your home folder" in err and f"{home}/leather" in err and sorted(os.listdir(home)) == [".profile"]


def test_a_loop_of_symbolic_links_is_bad_input(tmp_path, capsys):
    (tmp_path / "a").symlink_to(tmp_path / "b")
    (tmp_path / "b").symlink_to(tmp_path / "a")
    assert main(["generate", "--quick", "--out", str(tmp_path / "a"), "--no-progress"]) == 2
    assert "cannot be resolved" in capsys.readouterr().err


def test_temporaries_a_killed_render_or_export_left_are_not_carried_into_the_new_set(tmp_path):
    out = tmp_path / "out"
    with output_set(out) as stage:
        (stage / "a.txt").write_text("old")
    (out / ".material.mtlx.k2j4_x9q.tmp.mtlx").write_text("half a file")  # atomic_path's name for it
    (out / ".render.png.ab12cd34.tmp.png").write_text("half a render")
    (out / ".notes.txt").write_text("the user's hidden file")
    with output_set(out) as stage:
        (stage / "a.txt").write_text("new")
    assert sorted(os.listdir(out)) == [".notes.txt", "a.txt"]


def test_the_swap_waits_for_a_reader_of_the_set(tmp_path, capfd):
    """A render reads params.toml, then Mitsuba opens the maps by name: a swap in between gave an
    image of the new maps at the old parameters. The swap now waits for readers."""
    import threading

    out = tmp_path / "out"
    with output_set(out) as stage:
        (stage / "a.txt").write_text("old")
    reading, release, seen = threading.Event(), threading.Event(), []

    def reader():
        with outdir.reading_set(out):
            seen.append((out / "a.txt").read_text())
            reading.set()
            release.wait(10)
            seen.append((out / "a.txt").read_text())

    t = threading.Thread(target=reader)
    t.start()
    reading.wait(10)
    writer = threading.Thread(target=lambda: output_set_write(out, "new"))
    writer.start()
    time.sleep(0.5)
    assert writer.is_alive() and (out / "a.txt").read_text() == "old"  # waiting at the swap
    (out / "saved-meanwhile.png").write_text("a render saved while the swap waited")
    release.set()
    t.join(10)
    writer.join(10)
    assert seen == ["old", "old"] and (out / "a.txt").read_text() == "new"
    assert (out / "saved-meanwhile.png").is_file()  # carried over after the wait, not before
    assert "waiting for a reader" in capfd.readouterr().err


def output_set_write(out: Path, text: str) -> None:
    with output_set(out) as stage:
        (stage / "a.txt").write_text(text)


def test_render_reads_the_folder_and_loads_its_maps_under_the_readers_lock(two_sets, monkeypatch):
    import fcntl

    from leather_warp.render import scene

    root, _ = two_sets
    folder = root / "s1"
    held = []

    import mitsuba as mi
    load = mi.load_file

    def checking_load(*a, **k):
        fd = os.open(folder, os.O_RDONLY | os.O_DIRECTORY)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            held.append(False)
        except BlockingIOError:
            held.append(True)
        finally:
            os.close(fd)
        return load(*a, **k)

    monkeypatch.setattr(mi, "load_file", checking_load)
    scene.render(folder, mode="plain", camera="closeup", spp=1, size=(16, 16))
    assert held == [True]


def test_export_reads_the_folder_under_its_lock(two_sets, tmp_path, monkeypatch):
    """export read params.toml before taking the folder's lock, so a generate could swap in a new
    set between the read and the write (material files of the old set beside the new one)."""
    from leather_warp import material

    out = tmp_path / "m"
    shutil.copytree(two_sets[0] / "s1", out)
    read, locked = material.read_maps_folder, []

    def checking_read(*a, **k):
        try:
            outdir.check_not_busy(out)
            locked.append(False)
        except OutputBusy:
            locked.append(True)
        return read(*a, **k)

    monkeypatch.setattr(material, "read_maps_folder", checking_read)
    material.write_materials(out)
    assert locked == [True]


def test_a_closed_stdout_does_not_fail_a_finished_run(tmp_path):
    """``generate ... | head -0``: the last lines could not be printed, and the run said it failed
    and that the output was unchanged, though the new set was in place."""
    out = tmp_path / "out"
    p = subprocess.Popen(_generate(out, 1), stdout=subprocess.PIPE, stderr=subprocess.PIPE, cwd=ROOT)
    p.stdout.close()  # nobody reads: the first print gets EPIPE
    err = p.stderr.read().decode()
    assert p.wait(120) == 0, err
    assert err == "" and _set(out).keys() == set(OUTPUT_FILES)


def test_the_exchange_swaps_two_folders_in_one_step(tmp_path):
    a, b = tmp_path / "a", tmp_path / "b"
    a.mkdir()
    b.mkdir()
    (a / "x").write_text("a")
    (b / "x").write_text("b")
    if not exchange(a, b):
        pytest.skip("this kernel or file system has no RENAME_EXCHANGE")
    assert (a / "x").read_text() == "b" and (b / "x").read_text() == "a"


def test_without_the_exchange_the_fallback_swap_gives_the_same_result(tmp_path, monkeypatch):
    monkeypatch.setattr(outdir, "exchange", lambda a, b: False)
    out = tmp_path / "out"
    for text in ("old", "new"):
        with output_set(out) as stage:
            (stage / "a.txt").write_text(text)
    assert (out / "a.txt").read_text() == "new" and _leftovers(out) == []


# -- the command line ---------------------------------------------------------------------------
def _generate(out: Path, seed: int, *extra: str) -> list[str]:
    return [sys.executable, "-m", "leather_warp.cli", "generate", "--quick", "--out", str(out), "--seed",
            str(seed), "--no-progress", *extra]


@pytest.fixture(scope="module")
def two_sets(tmp_path_factory):
    """The hashes of two complete sets (seeds 1 and 2; outputs are byte-reproducible)."""
    root = tmp_path_factory.mktemp("sets")
    sets = {}
    for seed in (1, 2):
        subprocess.run(_generate(root / f"s{seed}", seed), check=True, capture_output=True, cwd=ROOT)
        sets[seed] = _set(root / f"s{seed}")
        assert sets[seed].keys() == set(OUTPUT_FILES)
    return root, sets


def test_a_kill_at_any_instant_leaves_the_old_set_or_the_new_one(two_sets, tmp_path):
    """SIGKILL at many instants of a run (start-up, growth, synthesis, writing, the swap): the
    folder is always the complete old set or the complete new set, never a mix, and the next
    run clears what the killed ones left."""
    root, sets = two_sets
    out = tmp_path / "out"
    shutil.copytree(root / "s1", out)
    t0 = time.perf_counter()
    subprocess.run(_generate(tmp_path / "timing", 2), check=True, capture_output=True, cwd=ROOT)
    whole = time.perf_counter() - t0
    seen = set()
    for k in range(12):
        proc = subprocess.Popen(_generate(out, 2), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, cwd=ROOT)
        time.sleep(whole * (0.35 + 0.6 * k / 11))  # the second half of the run: growth to the swap
        proc.kill()
        proc.wait()
        now = _set(out)
        assert now in (sets[1], sets[2]), f"kill {k}: a mixed set: {_differences(out, root)}"
        seen.add(1 if now == sets[1] else 2)
        if now == sets[2]:
            shutil.rmtree(out)
            shutil.copytree(root / "s1", out)
    subprocess.run(_generate(out, 2), check=True, capture_output=True, cwd=ROOT)
    assert _set(out) == sets[2] and _leftovers(out) == [], _differences(out, root)
    print(f"kills that left the old set / the new set: {sorted(seen)}")


def test_two_runs_into_one_folder_never_mix(two_sets, tmp_path):
    root, sets = two_sets
    out = tmp_path / "out"
    procs = [subprocess.Popen(_generate(out, seed), stdout=subprocess.PIPE, stderr=subprocess.PIPE, cwd=ROOT,
                              text=True) for seed in (1, 2)]
    results = [(p.wait(), p.stderr.read()) for p in procs]
    assert _set(out) in (sets[1], sets[2]), _differences(out, root)
    assert _leftovers(out) == []
    for rc, err in results:
        assert rc == 0 or (rc == 1 and "being written by another leather-warp run" in err
                           and len(err.strip().splitlines()) == 1), (rc, err)


@pytest.mark.parametrize("signum, code, line", [(signal.SIGINT, 130, "leather-warp: interrupted"),
                                                (signal.SIGTERM, 143, "leather-warp: interrupted (SIGTERM)")])
def test_an_interrupt_exits_at_once_with_one_line_and_the_old_set(two_sets, tmp_path, signum, code, line):
    root, sets = two_sets
    out = tmp_path / "out"
    shutil.copytree(root / "s1", out)
    # a growth long enough to be interrupted in the middle (the paper's 140-side mesh)
    # SIGINT as a terminal delivers it: a test run started in the background inherits it ignored,
    # and a Python started with SIGINT ignored never raises KeyboardInterrupt
    proc = subprocess.Popen(_generate(out, 2, "--set", "mesh.side=140", "--set", "maps.size=840"), stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, cwd=ROOT, text=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    time.sleep(3.0)
    sent = time.perf_counter()
    proc.send_signal(signum)
    rc = proc.wait(timeout=30)
    waited = time.perf_counter() - sent
    err = proc.stderr.read()
    if rc == 0:
        pytest.skip("the run ended before the signal")
    assert rc == code and err.strip().splitlines() == [line], (rc, err)
    assert waited < 1.0
    assert _set(out) == sets[1] and _leftovers(out) == [], _differences(out, root)


def test_a_full_disk_is_one_line_exit_1_and_the_old_set(two_sets, tmp_path, monkeypatch, capsys):
    root, sets = two_sets
    out = tmp_path / "out"
    shutil.copytree(root / "s1", out)
    from leather_warp import io

    def full(path, text):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(path))

    monkeypatch.setattr(io, "write_text", full)
    assert main(["generate", "--quick", "--seed", "2", "--out", str(out), "--no-progress"]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "No space left on device" in err[0] and "params.toml" in err[0]
    assert _set(out) == sets[1] and _leftovers(out) == [], _differences(out, root)


def test_a_map_name_taken_by_a_folder_does_not_stop_a_run(two_sets, tmp_path):
    root, sets = two_sets
    out = tmp_path / "out"
    (out / "normal.png").mkdir(parents=True)  # the new set replaces it
    assert main(["generate", "--quick", "--seed", "2", "--out", str(out), "--no-progress"]) == 0
    assert _set(out) == sets[2], _differences(out, root)


@pytest.mark.parametrize("case", ["out-is-a-file", "render-out-is-a-folder"])
def test_outputs_that_cannot_be_written_are_refused_before_any_work(two_sets, tmp_path, capsys, case):
    root, _ = two_sets
    if case == "out-is-a-file":
        target = tmp_path / "a-file"
        target.write_text("x")
        argv = ["generate", "--quick", "--out", str(target)]
        expect = "is a file, not a folder"
    else:
        target = tmp_path / "renders"
        target.mkdir()
        argv = ["render", "--maps", str(root / "s1"), "--out", str(target)]
        expect = "is a folder: give the PNG's file name"
    t = time.perf_counter()
    assert main(argv) == 2
    assert time.perf_counter() - t < 5.0  # nothing was grown or rendered
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and expect in err[0]


# -- inputs that used to be read wrongly or to end in a traceback --------------------------------
@pytest.fixture()
def bad_config(tmp_path):
    latin = tmp_path / "latin1.toml"
    latin.write_bytes('description = "gr\xfcn"\n'.encode("latin-1"))
    return latin


@pytest.mark.parametrize("argv, expect", [
    (["generate", "--quick", "--set", "crista.alpha=1.3\nseed=4"], "holds a line break"),
    (["generate", "--quick", "--set", "crista.alpha=1.3", "--set", "crista.alpha=1.5"], "is given 2 times"),
    (["generate", "--quick", "--config", "/dev/zero"], "is not a file"),
    (["generate", "--quick", "--config", "LATIN1"], "is not UTF-8 text"),
    (["render", "--maps", "MAPS", "--seed", "-1"], "--seed = -1 is out of range"),
    (["render", "--maps", "MAPS", "--seed", str(2**32)], "is out of range"),
    (["render", "--maps", "MAPS", "--density", "nan"], "--density = nan is out of range"),
    (["render", "--maps", "MAPS", "--density", "0"], "--density = 0.0 is out of range"),
    (["render", "--maps", "MAPS", "--density", "50"], "--density = 50.0 is for --mode displace only"),
    (["render", "--maps", "MAPS", "--variant", "cuda_ad_rgb"], "needs an NVIDIA GPU"),
    (["generate", "--quick", "--preset", ""], "--preset = '' is empty"),
    (["render", "--maps", "MAPS", "--size", ""], "--size = '' is empty"),
    (["sweep", "--seeds", "0", "--scheduler", ""], "--scheduler = '' is empty"),
    (["studio", "--host", ""], "--host = '' is empty"),
    (["generate", "--quick", "--seed", "abc"], "--seed = 'abc' is not an integer: allowed a whole number"),
    (["render", "--maps", "MAPS", "--exposure", "x"], "--exposure = 'x' is not a number: allowed a number"),
    (["sweep", "--seeds", "0", "--spp", "4"], "--spp = 4 is for --render only"),
    (["generate", "--quick", "--config", "bad\udcffname.toml"], "is not UTF-8 text: allowed names"),
    (["generate", "--quick", "--side", "24", "--set", "mesh.side=abc"], "--side and --set mesh.side are both given"),
    (["generate", "--quick", "--size", "256", "--set", "maps.size=999999"], "--size and --set maps.size are both"),
    (["generate", "--quick", "--seed", "3", "--set", "seed=-5"], "--seed and --set seed are both given"),
    (["generate", "--quick", "--set", "grain.amount=0.3", "--set", "grain.field=NOFILE"], "grain.field = 'NOFILE' is not a file"),
    (["generate", "--quick", "--side", "24", "--set", "growth.gain=0.09"], "was still moving its cells by more than 0.1"),
    (["render", "--maps", "MAPS", "--out", "MAPS/height.png"], "would replace the height.png of the output set"),
    (["render", "--maps", "MAPS", "--out", "MAPS/normal.PNG"], "would replace"),
    (["render", "--maps", "MAPS", "--exr", "--out", "MAPS/height.png"], "would replace"),
    (["render", "--maps", "MAPS", "--exr", "--out", "MAPS/r.png"], None),
])
def test_bad_input_matrix(argv, expect, two_sets, bad_config, tmp_path, capsys):
    import warp as wp

    if "cuda_ad_rgb" in argv and wp.is_cuda_available():
        pytest.skip("this machine has a GPU")
    root, _ = two_sets
    before = {p.name: p.read_bytes() for p in (root / "s1").iterdir() if p.is_file()}
    argv = [a.replace("MAPS", str(root / "s1")) if a.startswith("MAPS") else str(bad_config) if a == "LATIN1"
            else a for a in argv]
    if expect is None:  # the same render under a name of its own: written, the set untouched
        assert main(argv + ["--spp", "1", "--size", "32x18"]) == 0
        (root / "s1" / "r.png").unlink()
        (root / "s1" / "r.exr").unlink()
        assert {p.name: p.read_bytes() for p in (root / "s1").iterdir() if p.is_file()} == before
        return
    if argv[0] in ("generate", "sweep"):
        argv += ["--out", str(tmp_path / "never")]
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and expect in err[0], err
    assert not (tmp_path / "never").exists()  # --out is only made once the inputs are valid
    assert {p.name: p.read_bytes() for p in (root / "s1").iterdir() if p.is_file()} == before


def test_the_bare_command_prints_usage_and_version_prints_the_version(capsys):
    from leather_warp import __version__

    assert main([]) == 2
    out = capsys.readouterr().out
    assert "usage: leather-warp" in out and "generate" in out and "render" in out
    with pytest.raises(SystemExit):
        from leather_warp.cli import _build_parser

        _build_parser().parse_args(["--version"])
    assert capsys.readouterr().out.strip() == f"leather-warp {__version__}"


@pytest.mark.parametrize("mode", ["P", "LA", "1", "RGB"])
def test_grain_fields_are_read_as_what_they_show(tmp_path, mode):
    import numpy as np
    from PIL import Image

    from leather_warp.grain import read_direction_field

    grey = np.tile(np.linspace(0, 255, 64).astype(np.uint8), (8, 1))
    if mode == "1":
        grey = np.where(grey > 127, 255, 0).astype(np.uint8)
    img = Image.fromarray(grey, "L")
    img = img.convert(mode)  # grey as palette, grey + alpha, 1 bit, or saved as RGB
    path = tmp_path / f"field_{mode}.png"
    img.save(path)
    angle, _ = read_direction_field(path)
    shown = np.asarray(Image.open(path).convert("L"), dtype=np.float64) / 255.0
    if angle.ndim == 2:  # grey: 0…1 → 0…180°
        np.testing.assert_allclose(angle, shown * np.pi, atol=np.pi / 255)
    else:
        raise AssertionError(f"{mode}: read as {angle.shape}")


def test_a_huge_grain_field_is_refused_before_it_is_decoded(tmp_path, monkeypatch):
    from PIL import Image

    from leather_warp import grain
    from leather_warp.params import ParamError

    path = tmp_path / "big.png"
    Image.new("L", (300, 200)).save(path)
    monkeypatch.setattr(grain, "FIELD_MAX_PIXELS", 300 * 200 - 1)
    with pytest.raises(ParamError, match="300x200 pixels is more than"):
        grain.read_direction_field(path)


def test_maps_too_big_for_memory_are_refused_before_render_reads_them(two_sets, monkeypatch, capsys):
    import leather_warp.memory as memory

    root, _ = two_sets
    monkeypatch.setattr(memory, "available_memory", lambda: 128 * 128 * 64 - 1)  # 128² maps, one byte short
    assert main(["render", "--maps", str(root / "s1"), "--out", str(root / "never.png")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "128x128 pixels need about" in err[0]


def _cuda_count() -> int:
    import warp as wp

    return wp.get_cuda_device_count()


def test_a_bad_device_is_the_project_line_only(tmp_path):
    proc = subprocess.run(_generate(tmp_path / "out", 1, "--device", "cuda:7"), capture_output=True, text=True,
                          cwd=ROOT)
    assert proc.returncode == 2
    assert proc.stderr.strip().splitlines() == [
        "leather-warp: error: --device = 'cuda:7' is not available: allowed "
        + ", ".join(["cpu"] + [f"cuda:{i}" for i in range(_cuda_count())])]
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("error", [MemoryError(), RuntimeError("Failed to allocate 8519680 bytes on device 'cpu'")])
def test_running_out_of_memory_is_one_line_and_the_old_set(two_sets, tmp_path, monkeypatch, capsys, error):
    """A memory limit the check cannot see (say an address-space limit eaten by thread stacks)."""
    import importlib

    root, sets = two_sets
    out = tmp_path / "out"
    shutil.copytree(root / "s1", out)
    generate_module = importlib.import_module("leather_warp.generate")

    def fail(*args, **kwargs):
        raise error

    monkeypatch.setattr(generate_module, "write_maps", fail)
    assert main(["generate", "--quick", "--seed", "2", "--out", str(out), "--no-progress"]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "out of memory" in err[0]
    assert _set(out) == sets[1] and _leftovers(out) == []


_AT_THE_LIMIT = """
import importlib, resource, sys
G = importlib.import_module("leather_warp.generate")
from leather_warp.cli import main
from leather_warp.params import resolve
margin = int(sys.argv[1]) * 2**20
headroom = G.address_space_headroom


def limit_at_the_check():
    # RLIMIT_AS set, at the check, to what this run needs by the estimate plus ``margin``
    used = next(int(l.split()[1]) * 1024 for l in open("/proc/self/status") if l.startswith("VmSize:"))
    need = G.address_space_estimate(resolve(overrides={"mesh.side": 16, "maps.size": 2048}))
    resource.setrlimit(resource.RLIMIT_AS, (used + need + margin, resource.RLIM_INFINITY))
    return headroom()


G.address_space_headroom = limit_at_the_check
sys.exit(main(["generate", "--quick", "--size", "2048", "--out", sys.argv[2], "--no-progress"]))
"""


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="RLIMIT_AS and /proc are Linux's")
@pytest.mark.parametrize("margin_mib, code", [(8, 0), (-8, 2)])
def test_an_address_space_limit_that_passes_the_check_is_enough(tmp_path, margin_mib, code):
    """``ulimit -v``: a size the memory check lets through runs to the end under that limit
    (8 MiB above the estimate), and 8 MiB below it is refused with one line, before any work."""
    out = tmp_path / "out"
    proc = subprocess.run([sys.executable, "-c", _AT_THE_LIMIT, str(margin_mib), str(out)], capture_output=True,
                          text=True, cwd=ROOT, timeout=300)
    assert proc.returncode == code, proc.stderr[-2000:]
    if code == 0:
        assert sorted(_set(out)) == sorted(OUTPUT_FILES)
    else:
        assert proc.stderr.strip().splitlines()[-1].startswith("leather-warp: error: maps.size = 2048 needs about")
        assert "address space" in proc.stderr and "Traceback" not in proc.stderr and not out.exists()


def test_a_render_into_a_folder_whose_parent_cannot_be_written_goes_on_without_the_lock(tmp_path, monkeypatch):
    """``render --out ~/x.png`` locks the home folder, beside which a user cannot make a file:
    a writer of single files goes on without the lock (no generate could swap that folder), a
    generate does not (it could not stage its set there either)."""
    real_open = os.open

    def no_lock_files(path, *a, **k):
        if str(path).endswith(".lock"):
            raise PermissionError(errno.EACCES, "Permission denied", str(path))
        return real_open(path, *a, **k)

    monkeypatch.setattr(outdir.os, "open", no_lock_files)
    with folder_lock(tmp_path / "home", optional=True) as lock:
        assert lock is None
    with pytest.raises(PermissionError):
        with folder_lock(tmp_path / "home"):
            pass
    # a lock file that is there but cannot be opened (another user's) is not a reason to go on
    (tmp_path / ".home.lock").write_text("")
    with pytest.raises(PermissionError):
        with folder_lock(tmp_path / "home", optional=True):
            pass


def test_a_lock_that_never_matches_its_path_is_still_held_after_the_last_try(tmp_path, monkeypatch):
    """On a file system whose inode numbers disagree between stat and fstat, the re-check never
    succeeds: the last try keeps its lock instead of running unlocked."""
    real_fstat = os.fstat

    class Elsewhere:
        def __init__(self, st):
            self.st = st

        def __getattr__(self, name):
            return getattr(self.st, name)

        @property
        def st_ino(self):
            return -1

    monkeypatch.setattr(outdir.os, "fstat", lambda fd: Elsewhere(real_fstat(fd)))
    with folder_lock(tmp_path / "out") as lock:
        assert lock is not None and lock.is_file()
        with pytest.raises(OutputBusy):
            with folder_lock(tmp_path / "out"):
                pass


def test_a_run_from_a_removed_folder_can_still_write_elsewhere(tmp_path, monkeypatch):
    gone = tmp_path / "gone"
    gone.mkdir()
    monkeypatch.chdir(gone)
    gone.rmdir()  # the shell stands in a folder that no longer exists
    assert main(["generate", "--quick", "--out", str(tmp_path / "out"), "--no-progress"]) == 0
    assert (tmp_path / "out" / "height.exr").is_file()


def test_a_loop_of_symbolic_links_is_one_line(tmp_path, capsys):
    (tmp_path / "a").symlink_to(tmp_path / "b")
    (tmp_path / "b").symlink_to(tmp_path / "a")
    rc = main(["generate", "--quick", "--out", str(tmp_path / "a" / "out"), "--no-progress"])
    err = capsys.readouterr().err.strip()
    assert rc in (1, 2) and len(err.splitlines()) == 1 and "Traceback" not in err, err
