"""benchmarks/jobs: the GPU job scripts parse, and their helpers do what the jobs rely on.

No compile: the helpers are tried on a copy of a committed trained run.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
JOBS = ROOT / "benchmarks" / "jobs"
TRAINED = ROOT / "benchmarks" / "trained" / "s2-sparse-penalty1-2048envs"


def _helper(call: str, out: Path) -> subprocess.CompletedProcess:
    """Run ``call`` after sourcing common.sh, with this Python first on PATH."""
    env = {
        **os.environ,
        "OUT": str(out),
        "PATH": f"{Path(sys.executable).parent}{os.pathsep}{os.environ['PATH']}",
        "PYTHONPATH": str(ROOT),
    }
    return subprocess.run(
        ["bash", "-c", f"source benchmarks/jobs/common.sh; {call}"],
        cwd=ROOT,
        env=env,
        capture_output=True,
        text=True,
        timeout=120,
    )


@pytest.mark.parametrize("script", sorted(p.name for p in JOBS.glob("*.sh")))
def test_each_job_script_parses(script):
    done = subprocess.run(["bash", "-n", str(JOBS / script)], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr


def test_finished_reads_the_runs_epochs_from_its_config_and_checkpoint(tmp_path):
    run = tmp_path / "run"
    shutil.copytree(TRAINED, run)
    config = json.loads((run / "config.json").read_text())
    assert config["spec"]["epochs"] != 25  # trained to epoch 25 of more
    assert _helper(f"finished {run}", tmp_path / "out").returncode == 1
    config["spec"]["epochs"] = 25
    (run / "config.json").write_text(json.dumps(config))
    assert _helper(f"finished {run}", tmp_path / "out").returncode == 0


def test_pack_copies_the_small_files_and_leaves_the_replay_buffer(tmp_path):
    run = tmp_path / "s2-run"
    shutil.copytree(TRAINED, run)
    (run / "checkpoints" / "25" / "replay").mkdir()
    (run / "checkpoints" / "25" / "replay" / "big").write_bytes(b"0" * 1024)
    out = tmp_path / "out"
    done = _helper(f"pack {run}", out)
    assert done.returncode == 0, done.stderr
    packed = out / "trained" / "s2-run"
    assert sorted(p.name for p in packed.iterdir()) == [
        "checkpoints",
        "config.json",
        "eval.json",
        "metrics.csv",
    ]
    assert (packed / "checkpoints" / "25" / "state").is_dir()
    assert not (packed / "checkpoints" / "25" / "replay").exists()
    assert (run / "checkpoints" / "25" / "replay" / "big").exists()  # the run is untouched
