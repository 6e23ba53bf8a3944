"""Fixtures: a `vtol-sitl run` per test, on its own instance number, stopped afterwards."""
import os
import pathlib
import signal
import subprocess
import time

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[2]
BINARY = os.environ.get("VTOL_SITL_BIN", str(ROOT / "target" / "release" / "vtol-sitl"))


class Sitl:
    def __init__(self, instance, speedup, args=()):
        self.instance = instance
        self.gcs_port = 14550 + instance
        self.api_port = 14540 + instance
        self.proc = subprocess.Popen(
            [BINARY, "run", "--speedup", str(speedup), "--instance", str(instance), "--duration", "3600", *args],
            stdout=subprocess.DEVNULL,
            stderr=subprocess.PIPE,
            cwd=ROOT,
        )
        time.sleep(0.2)
        if self.proc.poll() is not None:
            raise RuntimeError("vtol-sitl run exited: " + self.proc.stderr.read().decode())

    def stop(self):
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGINT)
            try:
                self.proc.wait(timeout=5)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()


@pytest.fixture
def sitl(request):
    """`sitl(instance, speedup, args)` starts one; all are stopped when the test ends."""
    started = []

    def start(instance, speedup=10, args=()):
        s = Sitl(instance, speedup, args)
        started.append(s)
        return s

    yield start
    for s in started:
        s.stop()
