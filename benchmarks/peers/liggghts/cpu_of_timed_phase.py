#!/usr/bin/python3
"""Runs one LIGGGHTS command and writes the CPU seconds (user + system) it spent after a
marker line appeared in its log, i.e. in the timed phase of in.dense_*.

Why: the development box is shared, so LIGGGHTS's wall-clock "Loop time" includes the time
it waited for a core; CPU seconds over loop seconds tells how much of a core it really got.
The marker is polled every 20 ms in this (Python) process, whose own CPU time is not
counted; the CPU time at exit comes exactly from wait4(). Serial runs only: for mpirun the
ranks are grandchildren and their time would not be attributed correctly.

Usage: cpu_of_timed_phase.py LOG OUT.cpu MARKER -- command ...
Exit status: the command's.
"""
import os
import sys
import time


def ticks_of(pid):
    """utime + stime of a live process, in seconds (from /proc/PID/stat)."""
    with open(f"/proc/{pid}/stat") as f:
        fields = f.read().rsplit(")", 1)[1].split()
    # after the ')' of comm: state is field 3 of the man page; utime, stime are 14, 15
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def main():
    if len(sys.argv) < 6 or sys.argv[4] != "--":
        sys.exit(__doc__)
    log, out, marker, cmd = sys.argv[1], sys.argv[2], sys.argv[3].encode(), sys.argv[5:]
    pid = os.fork()
    if pid == 0:
        try:
            os.execvp(cmd[0], cmd)
        finally:
            os._exit(127)
    at_marker, offset = None, 0
    while True:
        done, status, usage = os.wait4(pid, os.WNOHANG)
        if done:
            break
        if at_marker is None:
            try:
                with open(log, "rb") as f:
                    f.seek(offset)
                    chunk = f.read()
                if marker in chunk:
                    at_marker = ticks_of(pid)
                else:  # reread the tail next time: the marker may be half written
                    offset = max(0, offset + len(chunk) - len(marker))
            except FileNotFoundError:
                pass
        time.sleep(0.02)
    code = os.waitstatus_to_exitcode(status)
    if code == 0 and at_marker is not None:
        with open(out, "w") as f:
            f.write(f"{usage.ru_utime + usage.ru_stime - at_marker:.3f}\n")
    sys.exit(code)


if __name__ == "__main__":
    main()
