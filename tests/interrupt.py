"""Children that Ctrl-C reaches, whatever the test run inherited.

A shell starts background jobs with SIGINT ignored, and a Python child keeps an ignored SIGINT
(as it should: that is how background jobs ignore the terminal's Ctrl-C). The tests that send
Ctrl-C to the command start it with the default disposition, as a terminal would.
"""

import signal
import subprocess


def interruptible(cmd: list[str], **kw) -> subprocess.Popen:
    """``subprocess.Popen(cmd, **kw)`` with SIGINT at its default disposition in the child."""
    return subprocess.Popen(
        cmd, preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL), **kw
    )
