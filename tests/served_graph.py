"""`umis up --serve` (or `--console`) started as a user starts it, for the graph tests."""
import subprocess
import time

READY = 'Ctrl-C stops the graph'


def start_served(cmd, env, timeout=240.0):
    """(process, the lines it printed up to READY): the command in a session of its own
    (Ctrl-C reaches its whole group), read until the graph holds or ``timeout`` s."""
    p = subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                         text=True, start_new_session=True)
    lines, deadline = [], time.monotonic() + timeout
    while time.monotonic() < deadline:
        line = p.stdout.readline()
        if not line:
            break
        lines.append(line)
        if READY in line:
            break
    return p, lines
