import subprocess
import sys

import pytest


def test_stubtest_extension_and_package():
    pytest.importorskip("mypy", reason="mypy is not installed")
    for module in ("softtouch._softtouch", "softtouch"):
        out = subprocess.run(
            [sys.executable, "-m", "mypy.stubtest", module],
            capture_output=True,
            text=True,
        )
        assert out.returncode == 0, module + ": " + out.stdout + out.stderr
