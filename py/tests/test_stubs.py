"""The `.pyi` stubs match the compiled module (mypy.stubtest), both ways: every name the module
has is in the stub and every name in the stub is in the module, so type checkers see the real API."""

import subprocess
import sys
from pathlib import Path

ALLOWLIST = Path(__file__).with_name("stubtest-allowlist.txt")


def test_stubs_match_the_compiled_module() -> None:
    run = subprocess.run(
        [sys.executable, "-m", "mypy.stubtest", "marblemaze._marblemaze", "--allowlist", str(ALLOWLIST)],
        capture_output=True,
        text=True,
        check=False,
    )
    assert run.returncode == 0, run.stdout + run.stderr
