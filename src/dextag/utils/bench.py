"""Benchmark reporting: print JSON (last line = the result object) and append a row to BENCHMARKS.md."""

from __future__ import annotations

import datetime as _dt
import json
import os
import platform
from pathlib import Path

BENCH_FILE = Path(os.environ.get("DEXTAG_BENCHMARKS", "BENCHMARKS.md"))


def machine_description() -> str:
    """A short description of the machine a number came from."""
    cpu = platform.processor() or platform.machine()
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    cpu = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    gpu = ""
    try:
        import torch

        if torch.cuda.is_available():
            gpu = ", " + torch.cuda.get_device_name(0)
    except Exception:  # torch missing or broken CUDA: CPU description is enough
        pass
    return f"{os.cpu_count()} cores, {cpu}{gpu}"


def record(name: str, result: dict, append: bool = True) -> dict:
    """Print `result` as one JSON line and append `| date | name | machine | json |` to BENCHMARKS.md."""
    result = {"bench": name, **result}
    line = json.dumps(result, sort_keys=False)
    if append:
        new = not BENCH_FILE.exists()
        with open(BENCH_FILE, "a") as f:
            if new:
                f.write("# Benchmarks\n\nAppended by `dextag bench …`; each row is one run (ratios are measured "
                        "within that run).\n\n| date (UTC) | bench | machine | result |\n|---|---|---|---|\n")
            date = _dt.datetime.now(_dt.timezone.utc).strftime("%Y-%m-%d %H:%M")
            f.write(f"| {date} | {name} | {machine_description()} | `{line}` |\n")
    print(line, flush=True)
    return result
