"""The Python examples of docs/kernels.md run as written and print what their comments say."""

import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
BLOCK = re.compile(r"```python\n(.*?)```", re.S)
PRINTED = re.compile(r"^\s*print\(.*\)\s+#\s*(.+)$", re.M)


def _blocks(page: str) -> list[str]:
    return BLOCK.findall((ROOT / "docs" / page).read_text(encoding="utf-8"))


def test_kernels_page_has_examples():
    assert len(_blocks("kernels.md")) >= 3


@pytest.mark.parametrize("index", range(len(_blocks("kernels.md"))))
def test_kernels_page_example_runs(index, tmp_path):
    code = _blocks("kernels.md")[index]
    # each in a process of its own: an example may set module options (enable_backward)
    run = subprocess.run([sys.executable, "-c", "import warp as wp\nwp.config.log_level = wp.LOG_ERROR\n" + code],
                         capture_output=True, text=True, cwd=tmp_path, timeout=300)
    assert run.returncode == 0, run.stderr[-2000:]
    assert run.stdout.split("\n")[:-1] == PRINTED.findall(code), run.stdout


def test_ci_page_makes_goldens_and_its_example_test_passes_against_them(tmp_path):
    """docs/ci.md: the block that writes the goldens, then the example test against them, in a
    process of its own (as a user's CI would run them)."""
    example, make_goldens = _blocks("ci.md")
    assert "def test_dashboard_leather_still_looks_the_same" in example
    code = (make_goldens + "\n" + example + "\nimport pathlib\n"
            "test_dashboard_leather_still_looks_the_same(pathlib.Path('run'))\nprint('passed')\n")
    run = subprocess.run([sys.executable, "-c", "import warp as wp\nwp.config.log_level = wp.LOG_ERROR\n" + code],
                         capture_output=True, text=True, cwd=tmp_path, timeout=600)
    assert run.returncode == 0 and run.stdout.strip().endswith("passed"), run.stderr[-2000:]
    assert not (tmp_path / "artifacts").exists()  # nothing failed, nothing written
