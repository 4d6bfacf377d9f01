"""What a command does not need it does not import: the Foxglove SDK only with ``--view``
(about 6 MiB of the main job's memory); the parser, ``--help`` and the light commands none of
numpy, OpenCV, SciPy or the attention package (a second of every ``python -m app`` start-up)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
HEAVY = ("numpy", "cv2", "scipy", "filterpy", "attention", "matplotlib", "mcap")


def _imported(code: str, *argv: str) -> set[str]:
    """The top-level packages among HEAVY (and ``gaze``) that a fresh interpreter running
    ``code`` has imported; ``argv`` are its arguments."""
    probe = (f"import sys\n{code}\nprint(' '.join(sorted({{m.split('.')[0] for m in sys.modules}}"
             f" & {set(HEAVY) | {'gaze', 'foxglove'}!r})))")
    out = subprocess.run([sys.executable, "-c", probe, *argv], capture_output=True, text=True,
                         check=True, cwd=ROOT).stdout
    return set(out.split("\n")[-2].split())


def test_the_cli_and_the_simulation_do_not_import_the_view() -> None:
    code = ("import sys, app.cli.main, app.cli.simulate, app.sim.simulation; "
            "print(sorted(m for m in sys.modules if m.split('.')[0] == 'foxglove'))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout.strip()
    assert out == "[]"


def test_the_parser_of_every_command_imports_nothing_heavy() -> None:
    """Every command's parser is built for any command line: none may import its work."""
    got = _imported("from app.cli.main import build_parser\nbuild_parser().parse_args"
                    "(['simulate'])")
    assert got == set()


@pytest.mark.parametrize("argv", [["simulate", "--help"], ["replay", "--help"],
                                  ["run", "--help"], ["experiment", "saccade"]])
def test_help_and_usage_errors_import_nothing_heavy(argv: list[str]) -> None:
    got = _imported("from app.cli.main import main\ntry:\n    main(sys.argv[1:])\n"
                    "except SystemExit:\n    pass", *argv)
    assert got == set()


def test_the_board_emulator_and_config_commands_import_neither_attention_nor_scipy() -> None:
    for argv in (["emulate-board", "--duration", "0"], ["config", "--json"]):
        got = _imported("from app.cli.main import main\nmain(sys.argv[1:])", *argv)
        assert not got & {"scipy", "attention", "filterpy", "cv2", "matplotlib"}, argv


def test_the_log_reader_does_not_import_attention() -> None:
    """The log's messages name the attention types for the type checker only."""
    got = _imported("import app.logs.messages, app.logs.reader, app.logs.writer")
    assert not got & {"scipy", "attention", "filterpy", "gaze"}
