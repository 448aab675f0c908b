"""The default progress display of Simulation.run (progress=True)."""
import sys
import time


class Printer:
    """One line, rewritten in place ("\\r"), at most five times a second; a
    terminal and a notebook's output cell both render it. The closing report
    ends the line."""

    def __init__(self, stream=None, interval=0.2):
        self.stream = stream
        self.interval = interval
        self._last = -1e9

    def __call__(self, info):
        now = time.monotonic()
        if not info["last"] and now - self._last < self.interval:
            return
        self._last = now
        eta = int(info["eta_seconds"])
        line = "\r[%5.1f%%] strain %.4g  %.0f steps/s  ETA %d:%02d:%02d   " % (
            100 * info["fraction"], info["strain"], info["steps_per_second"],
            eta // 3600, (eta // 60) % 60, eta % 60)
        stream = self.stream or sys.stderr
        stream.write(line + ("\n" if info["last"] else ""))
        stream.flush()
