"""A forked worker does not keep a claimed --out folder locked once its parent is gone."""

import multiprocessing
import os
import signal
import subprocess
import sys
import time

import pytest

CHILD = """
import multiprocessing, sys, time
from flexwing.io.outdir import claim_out_dir
ctx = multiprocessing.get_context("fork")
with claim_out_dir(sys.argv[1], "test"):
    w = ctx.Process(target=time.sleep, args=(60,))
    w.start()
    print(w.pid, flush=True)
    time.sleep(60)
"""


@pytest.mark.skipif("fork" not in multiprocessing.get_all_start_methods(), reason="no fork")
def test_a_killed_runs_forked_worker_does_not_hold_its_folder(tmp_path):
    """The run killed by SIGTERM (no cleanup) while its forked worker lives: a new run may
    claim the folder (was: refused, 'a test run (pid N) holds it', N the dead parent)."""
    from flexwing.io.outdir import claim_out_dir

    out = tmp_path / "out"
    run = subprocess.Popen([sys.executable, "-c", CHILD, str(out)], stdout=subprocess.PIPE,
                           text=True)  # fmt: skip
    worker = int(run.stdout.readline())
    try:
        run.send_signal(signal.SIGTERM)
        run.wait(30)
        with claim_out_dir(out, "test", overwrite=True):
            pass
    finally:
        os.kill(worker, signal.SIGKILL)
        time.sleep(0.1)
