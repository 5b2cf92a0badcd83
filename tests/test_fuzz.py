"""The fast subset of experiments/fuzz.py (issue 20): bad and edge inputs of every kind, each
run as the command in its own process under a 3 GiB memory cap and a timeout; every one must
keep the promise (exit 2 with one line naming the key and nothing written or lost, or a
clean success). The whole set: ``python experiments/fuzz.py`` (README, "Development")."""

import re
import signal
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def test_the_fuzz_script_generates_at_least_300_cases_of_every_kind():
    r = subprocess.run([sys.executable, "experiments/fuzz.py", "--list"], cwd=ROOT,
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr[-2000:]
    n = int(re.search(r"^(\d+) cases$", r.stdout, re.M).group(1))
    kinds = {line.split()[0] for line in r.stdout.splitlines()[:-1]}
    assert n >= 300
    assert kinds == {"scenario", "nesting", "mission", "geotiff", "huge", "cli", "signal",
                     "disk"}


@pytest.mark.slow
def test_the_fast_subset_keeps_every_promise():
    # the children get SIGINT's default handling from the script itself (preexec), so this
    # holds under nohup too
    r = subprocess.run([sys.executable, "experiments/fuzz.py", "--fast", "--jobs", "2"],
                       cwd=ROOT, capture_output=True, text=True, timeout=900,
                       preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_IGN))
    counts = re.search(r"fuzz: (\d+) cases: (\d+) kept, (\d+) broken, (\d+) skipped",
                       r.stdout)
    assert counts, r.stdout[-3000:] + r.stderr[-2000:]
    total, kept, broken, skipped = map(int, counts.groups())
    assert broken == 0 and r.returncode == 0, r.stdout[-3000:]
    assert total >= 40 and kept + skipped == total
