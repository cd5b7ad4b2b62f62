"""The examples in the package's docstrings run and print what they say (``>>>`` lines)."""

import doctest
import importlib
from pathlib import Path

import pytest
import warp as wp

import leather_warp

PACKAGE = Path(leather_warp.__file__).parent
MODULES = sorted(
    ".".join(("leather_warp", *p.relative_to(PACKAGE).with_suffix("").parts)).removesuffix(".__init__")
    for p in PACKAGE.rglob("*.py") if ">>> " in p.read_text(encoding="utf-8"))


def test_the_package_has_docstring_examples():
    assert {"leather_warp", "leather_warp.growth", "leather_warp.params"} <= set(MODULES)


@pytest.mark.parametrize("name", MODULES)
def test_docstring_examples_run(name):
    # Warp's start-up and module-load lines are not the example's output: conftest.py sets Warp's
    # log level to errors only, and Warp starts before the example does
    assert wp.config.log_level == wp.LOG_ERROR
    wp.init()
    result = doctest.testmod(importlib.import_module(name), optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE,
                             verbose=False, report=True)
    assert result.attempted > 0 and result.failed == 0, f"{name}: {result.failed} of {result.attempted} examples failed"
