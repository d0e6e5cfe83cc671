"""Progress of a stage over simulated time: a tqdm bar with steps/s and ETA for a terminal, or one JSON
line every 2 s for a parent process (run/side_by_side.py)."""
from __future__ import annotations

import json
import time as _time


class StageProgress:
    """tqdm bar over simulated time with steps/s and ETA."""

    def __init__(self, name, t0, t1):
        from tqdm import tqdm
        self.t0, self.t1 = t0, t1
        # postfix as a one-item list: tqdm prefixes a string postfix with ", "
        self.bar = tqdm(total=1000, desc=f"stage {name}", unit="‰", leave=True, postfix=[f"{t0:.4g} s"],
                        bar_format="{desc}: {percentage:3.0f}%|{bar}| t={postfix[0]} [{elapsed}<{remaining}]")
        self.last = 0
        self.wall0 = _time.perf_counter()
        self.steps = 0

    def update(self, t):
        self.steps += 50
        k = int(1000 * (t - self.t0) / max(self.t1 - self.t0, 1e-300))
        if k > self.last:
            rate = self.steps / max(_time.perf_counter() - self.wall0, 1e-9)
            self.bar.postfix = [f"{t:.4g} s, {rate:.0f} steps/s"]
            self.bar.update(k - self.last)
            self.last = k

    def close(self):
        self.bar.close()


class JsonProgress:
    """One JSON line on stdout per 2 s of wall time: stage, its index, the fraction done, steps/s."""

    def __init__(self, name, index, t0, t1):
        self.name, self.index, self.t0, self.t1 = name, index, t0, t1
        self.wall0 = self.last = _time.perf_counter()
        self.steps = 0

    def update(self, t):
        self.steps += 50
        now = _time.perf_counter()
        if now - self.last >= 2.0:
            self.last = now
            self._emit(min(max((t - self.t0) / max(self.t1 - self.t0, 1e-300), 0.0), 1.0))

    def _emit(self, fraction):
        print(json.dumps({"progress": {"stage": self.name, "index": self.index, "fraction": round(fraction, 4),
                                       "steps_per_s": self.steps / max(_time.perf_counter() - self.wall0, 1e-9)}}),
              flush=True)

    def close(self):
        self._emit(1.0)
