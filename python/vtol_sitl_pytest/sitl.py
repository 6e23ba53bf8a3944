"""A `vtol-sitl run` on free ports (`--ports auto`), and helpers to read releases."""
import json
import os
import shutil
import socket
import subprocess
import threading
import time
from collections import deque

# How many of the vehicle's last stderr lines a Sitl keeps (for `stderr_tail` and the
# error when it dies).
_STDERR_LINES_KEPT = 200


def binary():
    """The vtol-sitl binary: $VTOL_SITL_BIN, else `vtol-sitl` on PATH."""
    b = os.environ.get("VTOL_SITL_BIN") or shutil.which("vtol-sitl")
    if not b:
        raise RuntimeError("vtol-sitl not found: set VTOL_SITL_BIN or put it on PATH")
    return b


def _free_udp_port():
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class Sitl:
    """A running vehicle (at 10 times real time by default: a Python client such as pymavlink
    parses some thousands of messages a second, and at `speedup="max"` the vehicle sends more
    than that, so the kernel would drop telemetry; MAVSDK and `vtol-sitl fly` keep up at max). `pymavlink` and `mavsdk` are the connection strings to give the
    clients (each listens where the vehicle sends first); `ports` is the SITL's ports line."""

    def __init__(self, speedup=10, args=(), hold=True, cwd=None, start_timeout_s=15.0):
        self.ground_port = _free_udp_port()
        self.api_port = _free_udp_port()
        cmd = [binary(), "run", "--ports", "auto", "--speedup", str(speedup),
               "--ground-peer", f"127.0.0.1:{self.ground_port}",
               "--api-peer", f"127.0.0.1:{self.api_port}"]
        cmd.append("--hold" if hold else "--no-hold")
        cmd.extend(str(a) for a in args)
        self.proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, cwd=cwd)
        line = self.proc.stdout.readline().decode()
        if not line.strip():
            self.proc.wait(timeout=start_timeout_s)
            err = self.proc.stderr.read().decode().strip().splitlines()
            raise RuntimeError("vtol-sitl run did not start: " + (err[-1] if err else "no output"))
        self.ports = json.loads(line)
        # The vehicle's output is read for as long as it runs: a pipe nobody reads fills
        # (64 KiB), and a vehicle whose warnings then block on stderr stops flying.
        self._stderr_tail = deque(maxlen=_STDERR_LINES_KEPT)
        self._drains = [
            _drain(self.proc.stdout, None),
            _drain(self.proc.stderr, self._stderr_tail),
        ]
        self.pymavlink = f"udpin:127.0.0.1:{self.ground_port}"
        self.mavsdk = f"udpin://127.0.0.1:{self.api_port}"

    def stop(self):
        """Stops the vehicle (SIGTERM, then SIGKILL)."""
        if self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(timeout=5)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
        for t in getattr(self, "_drains", ()):
            t.join(timeout=5)
        for f in (self.proc.stdout, self.proc.stderr):
            if f:
                f.close()

    def stderr_tail(self):
        """The vehicle's last lines on stderr (its warnings), oldest first."""
        return [line.decode(errors="replace").rstrip("\n") for line in self._stderr_tail]

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.stop()


def _drain(pipe, keep):
    """Reads `pipe` to its end on a daemon thread, keeping its lines in `keep` (a bounded deque)
    or dropping them."""
    def run():
        try:
            for line in pipe:
                if keep is not None:
                    keep.append(line)
        except (OSError, ValueError):  # closed under us at stop
            pass
    t = threading.Thread(target=run, daemon=True, name="vtol-sitl output")
    t.start()
    return t


def start_sitl(speedup=10, vehicle=None, controller=None, args=(), hold=True, cwd=None):
    """Starts a vehicle; stop it with `.stop()` or use it in a `with` block."""
    extra = list(args)
    if vehicle:
        extra += ["--vehicle", str(vehicle)]
    if controller:
        extra += ["--controller", str(controller)]
    return Sitl(speedup=speedup, args=extra, hold=hold, cwd=cwd)


def wait_for_release(master, timeout_s=60.0):
    """Waits (wall time) for the vehicle's release text ("payload NAME released"); returns
    (time_boot_ms of the last position before it, station name)."""
    t_ms = 0
    end = time.time() + timeout_s
    while time.time() < end:
        m = master.recv_match(type=["GLOBAL_POSITION_INT", "STATUSTEXT"], blocking=True, timeout=1)
        if m is None:
            continue
        if m.get_type() == "GLOBAL_POSITION_INT":
            t_ms = m.time_boot_ms
        elif m.text.startswith("payload ") and " released" in m.text:
            return t_ms, m.text.split()[1]
    raise TimeoutError("no release within %s s" % timeout_s)


def release_excursion(master, release_ms, window_s=30.0, timeout_s=60.0):
    """The largest |relative altitude - altitude at the release| over `window_s` of vehicle
    time after a release at `release_ms` (from GLOBAL_POSITION_INT), m."""
    base = None
    worst = 0.0
    end = time.time() + timeout_s
    while time.time() < end:
        m = master.recv_match(type="GLOBAL_POSITION_INT", blocking=True, timeout=1)
        if m is None:
            continue
        alt = m.relative_alt * 1e-3
        if base is None:
            base = alt
        worst = max(worst, abs(alt - base))
        if m.time_boot_ms - release_ms >= window_s * 1e3:
            return worst
    raise TimeoutError("the window did not end within %s s" % timeout_s)
