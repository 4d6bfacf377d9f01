"""What a command does not need it does not import: the Foxglove SDK only with ``--view``
(about 6 MiB of the main job's memory)."""

from __future__ import annotations

import subprocess
import sys


def test_the_cli_and_the_simulation_do_not_import_the_view() -> None:
    code = ("import sys, app.cli.main, app.cli.simulate, app.sim.simulation; "
            "print(sorted(m for m in sys.modules if m.split('.')[0] == 'foxglove'))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout.strip()
    assert out == "[]"
