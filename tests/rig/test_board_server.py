"""labkit.rig.board_server: the virtual board's process, one host at a time on its socket,
ending when its host is gone or the cable is pulled."""

from __future__ import annotations

from conftest import eventually


def test_a_host_gone_without_clean_up_leaves_its_board_to_end_cleanly():
    """os._exit with the motor on: the board's process notices its host is gone (its
    parent's pid, while the keep-alive child still holds the stdin pipe; then EOF) and ends
    without an error — a reader thread blocked on stdin once made it abort at shutdown."""
    import subprocess
    import sys
    from pathlib import Path

    script = ("import os, time\n"
              "from labkit.rig import connect, protocol as p\n"
              "rig = connect('virtual')\n"
              "rig.set_mode(p.MODE_OPEN_LOOP)\n"
              "rig.set_voltage(3.0)\n"
              "print(rig.board._process.pid, flush=True)\n"
              "time.sleep(0.3)\n"
              "os._exit(0)\n")
    done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                          timeout=120)
    pid = int(done.stdout.split()[0])

    def gone() -> bool:
        try:
            stat = Path(f"/proc/{pid}/stat").read_text()
        except OSError:
            return True
        return stat.rsplit(")", 1)[1].split()[0] == "Z"
    assert eventually(gone, timeout=20), "the board outlived its host"
    assert "Fatal Python error" not in done.stderr and "Traceback" not in done.stderr, \
        done.stderr
