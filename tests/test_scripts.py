"""The scripts users run: they must keep working."""

import json
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent


@pytest.mark.slow
def test_bench_quick_runs_and_writes_its_table(tmp_path):
    out = tmp_path / "bench.json"
    proc = subprocess.run([sys.executable, str(ROOT / "scripts" / "bench.py"), "--quick", "--json", str(out)],
                          capture_output=True, text=True, cwd=ROOT, timeout=900)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert "| case | median [s]" in proc.stdout
    rows = json.loads(out.read_text())["rows"]
    cases = " ".join(r["case"] for r in rows)
    for needle in ("growth step, NumPy", "growth step, Warp", "synthesis", "growth to steady state",
                   "kernel compile", "leather-warp generate", "leather-warp render"):
        assert needle in cases
    assert all(r["median_s"] > 0 for r in rows)
