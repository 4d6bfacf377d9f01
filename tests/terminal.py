"""How a process started from a terminal begins: Ctrl-C (SIGINT) at its default, so that a
test sending SIGINT acts as the user does, even when the test run itself was started in the
background of a script (where the shell starts it with SIGINT ignored, and children inherit
that)."""

from __future__ import annotations

import signal


def as_from_a_terminal() -> None:
    """``preexec_fn`` for subprocess.Popen: SIGINT back to its default in the child."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)
