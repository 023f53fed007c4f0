"""CoReSAC on a CPU keeps the memory an update frees (sb3_core/allocator.py): no page faults for buffers freed and
allocated again, and the same arithmetic as with the system's malloc.

Each check runs in a fresh interpreter, since malloc's settings belong to the whole process.
"""

from __future__ import annotations

import json
import os
import platform
import subprocess
import sys
from pathlib import Path

import pytest

from sb3_core.allocator import MALLOC_ENV

TESTS = Path(__file__).parent
ROUNDS = 10
BLOCK_PAGES = 64 * 2**20 // 4096  # one 64 MiB block in 4 KiB pages

pytestmark = pytest.mark.skipif(
    platform.system() != "Linux" or platform.libc_ver()[0] != "glibc", reason="mallopt is glibc's"
)

# Builds a tiny CoReSAC on the CPU and trains it, then allocates, touches and frees a 64 MiB tensor ROUNDS times and
# counts the page faults of those rounds (two uncounted rounds first). Prints a JSON line.
CHILD = r"""
import json, resource, sys
import torch as th
sys.path.insert(0, sys.argv[1])
from pixel_toy_envs import CuePixelEnv, tiny_kwargs
from stable_baselines3.common.logger import configure
from sb3_core import CoReSAC
from sb3_core.allocator import keep_freed_memory
th.set_num_threads(1)
model = CoReSAC("CnnPolicy", CuePixelEnv(), **tiny_kwargs(learning_starts=60))
model.learn(80)
def churn():
    block = th.empty(16 * 2**20)  # 64 MiB of float32
    block.fill_(1.0)
    del block
churn()
churn()
before = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
for _ in range(int(sys.argv[2])):
    churn()
faults = resource.getrusage(resource.RUSAGE_SELF).ru_minflt - before
checksum = float(sum(p.double().sum() for p in model.policy.parameters()))
print(json.dumps({"applied": keep_freed_memory(), "faults": faults, "checksum": checksum}))
"""


def run_child(malloc: str | None) -> dict:
    environ = dict(os.environ)
    environ.pop(MALLOC_ENV, None)
    if malloc is not None:
        environ[MALLOC_ENV] = malloc
    out = subprocess.run(
        [sys.executable, "-c", CHILD, str(TESTS), str(ROUNDS)], env=environ, capture_output=True, text=True, timeout=300
    )
    assert out.returncode == 0, out.stderr[-2000:]
    return json.loads(out.stdout.strip().splitlines()[-1])


def test_freed_update_memory_is_reused_without_page_faults_and_the_arithmetic_is_the_same():
    kept = run_child(None)
    system = run_child("system")
    assert kept["applied"] is True and system["applied"] is False
    # glibc's mmap path faults every block in again. The kept heap reuses the freed block; it may grow once more,
    # when some other allocation lands in the freed block first, so allow up to two blocks' faults in all.
    assert system["faults"] >= 0.8 * ROUNDS * BLOCK_PAGES, (system, kept)
    assert kept["faults"] <= 2 * BLOCK_PAGES, (kept, system)
    # The allocator moves no arithmetic: the same seed trains to the same parameters, bit for bit.
    assert kept["checksum"] == system["checksum"]
