"""The `.pyi` stubs match the compiled module (mypy.stubtest), so type checkers see the real API."""

import subprocess
import sys


def test_stubs_match_the_compiled_module() -> None:
    run = subprocess.run(
        [sys.executable, "-m", "mypy.stubtest", "marblemaze._marblemaze", "--ignore-missing-stub"],
        capture_output=True,
        text=True,
        check=False,
    )
    assert run.returncode == 0, run.stdout + run.stderr
