"""benchmarks/jobs: the GPU job scripts parse, and their helpers do what the jobs rely on.

No compile: the helpers are tried on a copy of a committed trained run.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import tarfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
JOBS = ROOT / "benchmarks" / "jobs"
TRAINED = ROOT / "benchmarks" / "trained" / "s2-sparse-penalty1-2048envs"


def _helper(call: str, out: Path, bin_dir: Path | None = None) -> subprocess.CompletedProcess:
    """Run ``call`` after sourcing common.sh, with ``bin_dir`` (default: this
    Python's) first on PATH."""
    env = {
        **os.environ,
        "OUT": str(out),
        "PATH": f"{bin_dir or Path(sys.executable).parent}{os.pathsep}{os.environ['PATH']}",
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


def _echoing_python(tmp_path: Path, prefix: str = "", only: str | None = None) -> Path:
    """A folder whose ``python3`` prints its command line (after ``prefix``, expanded
    by bash) instead of running it: what a job would run, without running it. With
    ``only`` (a script name), just that script is echoed, exiting ``$FAKE_RC`` (0 by
    default), and every other python3 command runs for real (the jobs' helpers)."""
    fake = tmp_path / "bin"
    fake.mkdir()
    echo = f'echo "{prefix}python3 $*"'
    if only is None:
        script = f"#!/bin/bash\n{echo}\n"
    else:
        script = (
            f'#!/bin/bash\ncase "$1" in {only}) {echo}; exit "${{FAKE_RC:-0}}";; esac\n'
            f'exec {sys.executable} "$@"\n'
        )
    (fake / "python3").write_text(script)
    (fake / "python3").chmod(0o755)
    return fake


def _job_logs(tmp_path: Path, *calls: str) -> dict[str, str]:
    """Each job call with the echoing python (what it would run, nothing run); the
    logs it left under $OUT, by name without .log."""
    fake, out = _echoing_python(tmp_path), tmp_path / "out"
    for call in calls:
        _helper(call, out, fake)
    return {p.stem: p.read_text() for p in out.glob("*.log")}


def test_finished_reads_the_runs_epochs_from_its_config_and_checkpoint(tmp_path):
    run = tmp_path / "run"
    shutil.copytree(TRAINED, run)
    config = json.loads((run / "config.json").read_text())
    assert config["spec"]["epochs"] != 25  # trained to epoch 25 of more
    assert _helper(f"finished {run}", tmp_path / "out").returncode == 1
    config["spec"]["epochs"] = 25
    (run / "config.json").write_text(json.dumps(config))
    assert _helper(f"finished {run}", tmp_path / "out").returncode == 0


def _kept_run(tmp_path: Path, kept: tuple[int, ...], success: dict[int, float] | None) -> Path:
    """A copy of the committed run, finished at its epoch 25, with checkpoints ``kept``
    and its metrics.csv's test success set to ``success`` (0 elsewhere; None: every
    cell blank)."""
    run = tmp_path / "runs" / "s2-run"
    shutil.copytree(TRAINED, run)
    for epoch in kept:
        if epoch != 25:
            shutil.copytree(run / "checkpoints" / "25", run / "checkpoints" / str(epoch))
    config = json.loads((run / "config.json").read_text())
    config["spec"]["epochs"] = 25
    (run / "config.json").write_text(json.dumps(config))
    lines = (run / "metrics.csv").read_text().splitlines()
    header = lines[0].split(",")
    column, rows = header.index("test/is_success"), []
    for line in lines[1:]:
        cells = line.split(",")
        cells[column] = "" if success is None else str(success.get(int(cells[0]), 0.0))
        rows.append(",".join(cells))
    (run / "metrics.csv").write_text("\n".join([lines[0], *rows]) + "\n")
    return run


def test_best_kept_is_the_kept_epoch_of_highest_test_success_the_newest_among_equals(tmp_path):
    # epoch 20 tests best, but is not kept; of 23-25, 23 and 24 tie: the newer wins
    run = _kept_run(tmp_path, (23, 24, 25), {20: 0.9, 23: 0.5, 24: 0.5, 25: 0.3})
    done = _helper(f"best_kept {run}", tmp_path / "out")
    assert (done.returncode, done.stdout) == (0, "24\n"), done.stderr


def _evaluating_python(tmp_path: Path) -> Path:
    """A folder whose ``python3`` echoes train.py and eval.py (as :func:`_echoing_python`),
    eval.py then writing ``{"checkpoint_epoch": its --epoch or "last"}`` to the run's
    eval.json, or exiting ``$FAKE_RC`` when set, and runs every other command for real."""
    fake = tmp_path / "bin"
    fake.mkdir()
    (fake / "python3").write_text(
        "#!/bin/bash\n"
        'case "$1" in\n'
        '  train.py) echo "python3 $*"; exit 0 ;;\n'
        '  eval.py) echo "python3 $*"; epoch=last\n'
        "    while [ $# -gt 0 ]; do\n"
        "      case $1 in --run) run=$2 ;; --epoch) epoch=$2 ;; esac; shift\n"
        "    done\n"
        '    [ -n "${FAKE_RC:-}" ] && exit "$FAKE_RC"\n'
        '    echo "{\\"checkpoint_epoch\\": \\"$epoch\\"}" > "$run/eval.json"; exit 0 ;;\n'
        "esac\n"
        f'exec {sys.executable} "$@"\n'
    )
    (fake / "python3").chmod(0o755)
    return fake


def _packed_checkpoints(packed_file: Path) -> set[str]:
    with tarfile.open(packed_file) as packed:
        return {n.split("/")[2] for n in packed.getnames() if "/checkpoints/" in n}


def test_default_preset_job_evaluates_the_best_kept_epoch_beside_the_last(tmp_path):
    fake, out = _evaluating_python(tmp_path), tmp_path / "out"
    run = _kept_run(tmp_path, (23, 24, 25), {24: 0.6, 25: 0.4})
    (run / "eval-epoch13.json").write_text("{}")  # an earlier call's best: not today's
    call = f"RUN={run} SCENARIO=s2 KEEP=3 bash benchmarks/jobs/default_preset.sh"
    done = _helper(call, out, fake)
    assert done.returncode == 0, done.stderr
    best = (out / "s2-run-eval-epoch24.log").read_text()
    assert f"eval.py --run {run} --episodes 100000 --chunk 25000 --compare-paper --epoch 24" in best
    assert "--epoch" not in (out / "s2-run-eval.log").read_text()  # the last, as before
    assert json.loads((run / "eval-epoch24.json").read_text()) == {"checkpoint_epoch": "24"}
    assert json.loads((run / "eval.json").read_text()) == {"checkpoint_epoch": "last"}
    assert not (run / "eval-epoch13.json").exists()
    assert _packed_checkpoints(out / "s2-run.tar.gz") == {"25", "24"}
    with tarfile.open(out / "s2-run.tar.gz") as packed:
        assert {n for n in packed.getnames() if "/eval" in n} == {
            "s2-run/eval.json",
            "s2-run/eval-epoch24.json",
        }
    # A failed evaluation of the best epoch leaves no eval-epochN.json (not the last's
    # eval.json under its name) and packs the last checkpoint alone.
    run = _kept_run(tmp_path / "failed", (23, 24, 25), {24: 0.6})
    (run / "eval.json").write_text('{"checkpoint_epoch": "last"}')
    call = f"FAKE_RC=1 RUN={run} SCENARIO=s2 KEEP=3 bash benchmarks/jobs/default_preset.sh"
    _helper(call, out, fake)
    assert "--epoch 24" in (out / "s2-run-eval-epoch24.log").read_text()
    assert not list(run.glob("eval-epoch*.json"))
    assert _packed_checkpoints(out / "s2-run.tar.gz") == {"25"}
    # When the best is the last, one evaluation, one checkpoint; and without test success
    # in metrics.csv for the kept epochs, no best at all.
    for name, success in (("again", {25: 0.6}), ("blank", None)):
        run = _kept_run(tmp_path / name, (23, 24, 25), success)
        done = _helper(
            f"RUN={run} SCENARIO=s2 KEEP=3 bash benchmarks/jobs/default_preset.sh", out, fake
        )
        assert done.returncode == 0, done.stderr
        assert not list(run.glob("eval-epoch*.json")), name
        assert _packed_checkpoints(out / "s2-run.tar.gz") == {"25"}, name


def test_pack_writes_one_file_of_the_small_files_and_checkpoints_without_the_buffer(tmp_path):
    run = tmp_path / "s2-run"
    shutil.copytree(TRAINED, run)
    shutil.copytree(run / "checkpoints" / "25", run / "checkpoints" / "7")  # an older one
    shutil.copytree(run / "checkpoints" / "25", run / "checkpoints" / "3")
    # a save cut short: the checkpointer's temporary folder of a newer epoch
    shutil.copytree(run / "checkpoints" / "25", run / "checkpoints" / "26.orbax-checkpoint-tmp-1")
    for epoch in ("25", "7"):
        (run / "checkpoints" / epoch / "replay").mkdir()
        (run / "checkpoints" / epoch / "replay" / "big").write_bytes(b"0" * 1024)
    out = tmp_path / "out"
    done = _helper(f"pack {run} 7", out)
    assert done.returncode == 0, done.stderr
    assert [p.name for p in out.iterdir()] == ["s2-run.tar.gz"]
    with tarfile.open(out / "s2-run.tar.gz") as packed:
        names = set(packed.getnames())
    assert {"s2-run/config.json", "s2-run/metrics.csv", "s2-run/eval.json"} <= names
    checkpoints = {n.split("/")[2] for n in names if n.startswith("s2-run/checkpoints/")}
    assert checkpoints == {"25", "7"}  # the newest and the one asked for, not 3 nor 26's tmp
    assert "s2-run/checkpoints/25/state/_METADATA" in names
    assert not [n for n in names if "/replay" in n]
    assert (run / "checkpoints" / "25" / "replay" / "big").exists()  # the run is untouched


def test_then_profile_runs_the_job_and_profiles_only_in_the_time_left(tmp_path):
    job = tmp_path / "job.sh"
    job.write_text('echo "the job ran"; exit 3\n')
    done = _helper(f"BUDGET=0 bash benchmarks/jobs/then_profile.sh {job}", tmp_path / "out")
    assert done.returncode == 3, done.stderr  # the job's exit status
    assert "the job ran" in done.stdout and "of BUDGET=0: no profile" in done.stdout
    missing = _helper("bash benchmarks/jobs/then_profile.sh nothing.sh", tmp_path / "out")
    assert missing.returncode == 2 and "usage: then_profile.sh JOB_SCRIPT" in missing.stderr


def test_piece_resumes_with_the_jobs_keep_checkpoints_and_epochs_and_not_its_other_flags(
    tmp_path,
):
    fake = _echoing_python(tmp_path)
    run, out = tmp_path / "run", tmp_path / "out"
    call = f"piece {run} log 60 --scenario s1 --epochs 25 --keep-checkpoints 30"
    fresh = _helper(call, out, fake)
    assert fresh.returncode == 0, fresh.stderr
    assert (
        f"train.py --run-dir {run} --scenario s1 --epochs 25 --keep-checkpoints 30 "
        "--time-limit 60" in fresh.stdout
    )
    (run / "checkpoints").mkdir(parents=True)
    resumed = _helper(call, out, fake).stdout.strip().splitlines()[-1]
    # --epochs is the new total (train.py --resume RUN --epochs N extends a finished run)
    assert resumed.startswith(
        f"python3 train.py --resume {run} --epochs 25 --keep-checkpoints 30 --time-limit 60"
    )
    assert "--scenario" not in resumed
    plain = _helper(f"piece {run} log 60 --scenario s1", out, fake).stdout.strip().splitlines()
    assert plain[-1].startswith(f"python3 train.py --resume {run} --time-limit 60"), plain


@pytest.mark.parametrize(
    "when, run, stage, epochs",
    [
        ("", "runs/s2-curriculum-gated-s1", "8@0.8", 21),  # the default: the measured recipe
        ("25", "runs/s2-curriculum-fresh-s1", "25", 40),  # v17's fixed epoch, and its 40 epochs
        ("8@0.9", "runs/s2-curriculum-gated-s1", "8@0.9", 21),
    ],
)
def test_curriculum_job_stages_after_its_epoch_or_once_the_test_success_reaches_it(
    tmp_path, when, run, stage, epochs
):
    fake = _echoing_python(tmp_path)
    out = tmp_path / "out"
    _helper(f"SEED=1 WHEN={when} bash benchmarks/jobs/curriculum.sh", out, fake)
    (log,) = out.glob(f"{Path(run).name}.log")
    stage += ":collision-penalty=3,obstacle-clearance=0.03"
    line = (
        f"train.py --run-dir {run} --scenario s2 --seed 1 --epochs {epochs} --curriculum {stage} "
    )
    assert line in log.read_text()
    # The stage begins inside the run, as train.py requires ([1, epochs)).
    assert 1 <= int(stage.split(":")[0].split("@")[0]) < epochs
    assert "--time-limit 450 " in log.read_text()  # a piece and its pack fit a 600 s call
    _helper(f"SEED=1 WHEN={when} PHYSICS=xml bash benchmarks/jobs/curriculum.sh", out, fake)
    xml = (out / f"{Path(run).name}-xml.log").read_text()
    assert f"--run-dir {run}-xml " in xml and "--timestep none --max-contact-points none" in xml


def test_gated_seeds_job_tabulates_the_runs_on_disk_and_the_committed_ones(tmp_path):
    """Seed 0's run on this disk is used as it is, seed 1 comes from its committed
    run, seed 9 has neither and is left out, and seed 3's empty checkpoints folder is
    no run; one eval.py --reuse over the rest, whose exit status is the job's."""
    fake = _echoing_python(tmp_path, only="eval.py")  # the job's scan runs for real
    out, runs = tmp_path / "out", tmp_path / "runs"
    committed = ROOT / "benchmarks" / "trained" / "s2-curriculum-gated-2048envs"
    shutil.copytree(committed, runs / "s2-curriculum-gated-s0")
    (runs / "s2-curriculum-gated-s0" / "mine").write_text("")
    (runs / "s2-curriculum-gated-s3" / "checkpoints").mkdir(parents=True)
    call = f"RUNS={runs} EPISODES=7 SEEDS='0 1 9 3' bash benchmarks/jobs/seeds_row.sh"
    done = _helper(call, out, fake)
    assert done.returncode == 0, done.stdout + done.stderr
    assert f"seed 1: copied from {committed.relative_to(ROOT)}-s1" in done.stdout
    assert (runs / "s2-curriculum-gated-s1" / "config.json").read_text() == (
        Path(f"{committed}-s1") / "config.json"
    ).read_text()
    assert (runs / "s2-curriculum-gated-s0" / "mine").exists()  # not replaced
    # Each seed's epoch, and whether its run has all its epochs (seed 1: 20 of 35).
    assert f"seed 0: {runs}/s2-curriculum-gated-s0 at epoch 21 (not all its epochs)" in done.stdout
    assert f"seed 1: {runs}/s2-curriculum-gated-s1 at epoch 20 (not all its epochs)" in done.stdout
    assert "seed 9: no checkpoint in" in done.stdout and "seed 3: no checkpoint in" in done.stdout
    log = (out / "gated-seeds-eval.log").read_text()
    assert (
        f"eval.py --reuse --run {runs}/s2-curriculum-gated-s0 --run {runs}/s2-curriculum-gated-s1 "
        "--episodes 7 --chunk 25000 --compare-paper"
    ) in log
    assert (out / "s2-curriculum-gated-s1-eval.json").exists()  # the committed one's, copied back
    # A folder without a checkpoint is not replaced by the committed run.
    broken = tmp_path / "broken" / "s2-curriculum-gated-s1"
    (broken / "checkpoints").mkdir(parents=True)
    kept = _helper(f"RUNS={broken.parent} SEEDS=1 bash benchmarks/jobs/seeds_row.sh", out, fake)
    assert kept.returncode == 1 and "holds no checkpoint; move it away" in kept.stdout
    assert list(broken.iterdir()) == [broken / "checkpoints"]
    failed = _helper(f"FAKE_RC=3 RUNS={runs} SEEDS=0 bash benchmarks/jobs/seeds_row.sh", out, fake)
    assert failed.returncode == 3
    nothing = _helper(
        f"RUNS={tmp_path / 'none'} SEEDS=9 bash benchmarks/jobs/seeds_row.sh", out, fake
    )
    assert nothing.returncode == 1 and "no seed to evaluate" in nothing.stdout
    # The old name, which RESULTS.md's earlier commands use, is the same job.
    (out / "gated-seeds-eval.log").unlink()
    again = _helper(
        f"RUNS={runs} EPISODES=7 SEEDS=0 bash benchmarks/jobs/gated_seeds.sh", out, fake
    )
    assert (
        again.returncode == 0
        and f"seed 0: {runs}/s2-curriculum-gated-s0 at epoch 21" in again.stdout
    )
    assert "eval.py --reuse --run" in (out / "gated-seeds-eval.log").read_text()


def test_seeds_row_job_takes_the_s1_recipe_and_refuses_an_unknown_one(tmp_path):
    """RECIPE=s1 gathers the S1 default-physics runs (s1_default.sh's folders, else the
    committed -s1, -s2 ...): each committed seed trained its 10 epochs."""
    fake = _echoing_python(tmp_path, only="eval.py")
    out, runs = tmp_path / "out", tmp_path / "runs"
    call = f"RECIPE=s1 RUNS={runs} EPISODES=7 bash benchmarks/jobs/seeds_row.sh"
    done = _helper(call, out, fake)
    assert done.returncode == 0, done.stdout + done.stderr
    for seed, epoch in ((0, 10), (1, 10), (2, 10)):
        assert f"seed {seed}: {runs}/s1-default-s{seed} at epoch {epoch} (all its epochs)" in (
            done.stdout
        )
    committed = "benchmarks/trained/s1-sparse-2048envs-default"
    assert f"seed 0: copied from {committed}\n" in done.stdout + "\n"
    assert f"seed 2: copied from {committed}-s2" in done.stdout
    assert f"--run {runs}/s1-default-s2 --episodes 7" in (out / "s1-seeds-eval.log").read_text()
    assert (out / "s1-default-s1-eval.json").exists()
    wrong = _helper(f"RECIPE=s3 RUNS={runs} bash benchmarks/jobs/seeds_row.sh", out, fake)
    assert wrong.returncode == 2 and "unknown RECIPE 's3' (s2-gated or s1)" in wrong.stderr


def test_s1_default_job_trains_ten_epochs_of_the_default_in_pieces(tmp_path):
    log = _job_logs(tmp_path, "SEED=2 bash benchmarks/jobs/s1_default.sh")["s1-default-s2"]
    assert (
        "train.py --run-dir runs/s1-default-s2 --scenario s1 --reward sparse --seed 2 --epochs 10 "
        "--keep-checkpoints 1 --time-limit 450 --save-buffer-at-stop"
    ) in log


def test_default_preset_job_trains_the_dense_rows_and_refuses_an_unknown_case(tmp_path):
    logs = _job_logs(
        tmp_path,
        "SCENARIO=s2 REWARD=dense TL=300 bash benchmarks/jobs/default_preset.sh",
        "SCENARIO=s1 REWARD=dense SEED=1 EPOCHS=20 bash benchmarks/jobs/default_preset.sh",
        "SCENARIO=s1 REWARD=dense REACH=1 bash benchmarks/jobs/default_preset.sh",
        "SCENARIO=s2 REWARD=dense REACH=1 PENALTY=3 KEEP=5 bash benchmarks/jobs/default_preset.sh",
    )
    assert (
        "train.py --run-dir runs/s2-dense-default-s0 --scenario s2 --reward dense --seed 0 "
        "--epochs 15 --keep-checkpoints 1 --time-limit 300 --save-buffer-at-stop"
    ) in logs["s2-dense-default-s0"]
    assert "--scenario s1 --reward dense --seed 1 --epochs 20 " in logs["s1-dense-default-s1"]
    assert "--c-reach" not in logs["s1-dense-default-s1"] + logs["s2-dense-default-s0"]
    assert (
        "train.py --run-dir runs/s1-dense-default-s0-reach1 --scenario s1 --reward dense "
        "--seed 0 --epochs 15 --c-reach 1 --keep-checkpoints 1 "
    ) in logs["s1-dense-default-s0-reach1"]
    assert "--collision-penalty" not in logs["s1-dense-default-s0-reach1"]
    assert (
        "train.py --run-dir runs/s2-dense-default-s0-reach1-penalty3 --scenario s2 --reward dense "
        "--seed 0 --epochs 15 --c-reach 1 --collision-penalty 3 --keep-checkpoints 5 "
    ) in logs["s2-dense-default-s0-reach1-penalty3"]
    for bad, message in (
        ("SCENARIO=s3", "unknown SCENARIO 's3' (s1 or s2)"),
        ("SCENARIO=s1 PENALTY=3", "PENALTY applies to SCENARIO=s2 only"),
        ("REWARD=shaped", "unknown REWARD 'shaped' (sparse or dense)"),
    ):
        done = _helper(f"{bad} bash benchmarks/jobs/default_preset.sh", tmp_path / "bad")
        assert done.returncode == 2 and message in done.stderr, done.stderr
        assert not list((tmp_path / "bad").glob("*.log"))  # refused before any run


def test_ghost_job_trains_the_ghost_until_its_gate_then_the_solid_obstacle(tmp_path):
    logs = _job_logs(
        tmp_path,
        "SEED=2 bash benchmarks/jobs/ghost.sh",
        "SEED=2 PHYSICS=xml bash benchmarks/jobs/ghost.sh",
    )
    log, xml = logs["s2-ghost-s2"], logs["s2-ghost-s2-xml"]
    assert (
        "train.py --run-dir runs/s2-ghost-s2 --scenario s2 --seed 2 --epochs 25 --obstacle-ghost "
        "--curriculum 3@0.9:obstacle-ghost=false,collision-penalty=3 --keep-checkpoints 1 "
        "--time-limit"
    ) in log
    assert "--run-dir runs/s2-ghost-s2-xml " in xml
    assert "--keep-checkpoints 1 --timestep none --max-contact-points none --time-limit" in xml


@pytest.mark.parametrize("split, runs", [("0", 2), ("1", 4)])
def test_physics_lift_job_runs_its_cases_side_by_side_on_a_share_of_the_card(tmp_path, split, runs):
    fake = _echoing_python(tmp_path, prefix="$XLA_PYTHON_CLIENT_MEM_FRACTION ")
    out = tmp_path / "out"
    _helper(f"SPLIT={split} bash benchmarks/jobs/physics_lift.sh", out, fake)
    logs = {p.stem: p.read_text() for p in out.glob("*.log")}
    assert len(logs) == runs
    share = f"{0.9 / runs:.2f} python3 train.py --run-dir runs/"
    assert all(text.startswith(share) for text in logs.values()), logs
    assert (
        "--scenario s1 --timestep 0.008 --max-contact-points 12 --epochs 8 --keep-checkpoints 1"
        in logs["s1-dt0.008x5-contacts12"]
    )
    assert (
        "--scenario s2 --obstacle-ghost --timestep none --max-contact-points none --epochs 8"
        in logs["s2-ghost-xml-physics"]
    )


def test_paper_preset_job_runs_the_cases_it_is_given_side_by_side(tmp_path):
    fake = _echoing_python(tmp_path, prefix="$XLA_PYTHON_CLIENT_MEM_FRACTION ", only="train.py")
    out, runs = tmp_path / "out", tmp_path / "runs"  # not the repository's runs/
    done = _helper(
        f'RUNS={runs} CASES="s2-sparse s1-dense s2-dense" bash benchmarks/jobs/paper_preset.sh',
        out,
        fake,
    )
    with tarfile.open(out / "paper-preset-logs.tar.gz") as tar:
        logs = {
            Path(m.name).stem: tar.extractfile(m).read().decode()
            for m in tar.getmembers()
            if m.isfile()
        }
    assert sorted(logs) == ["paper-s1-dense", "paper-s2-dense", "paper-s2-sparse"], done.stdout
    for case, text in logs.items():
        scenario, reward = case.removeprefix("paper-").split("-")
        assert text.startswith(
            f"0.30 python3 train.py --run-dir {runs}/{case} --scenario {scenario} --reward {reward} "
            "--preset paper --num-envs 250 --n-cycles 10 --keep-checkpoints 1 --time-limit 420 "
        ), text
    assert "paper-s1-sparse" not in done.stdout  # not asked for
    bad = _helper(
        f'RUNS={runs} CASES="s1-sparse s3-dense" bash benchmarks/jobs/paper_preset.sh', out, fake
    )
    assert bad.returncode == 2 and "unknown case s3-dense" in bad.stdout


def test_physics_lift_job_s2_runs_the_real_task_on_the_scene_physics_for_two_seeds(tmp_path):
    logs = _job_logs(tmp_path, "S2=1 bash benchmarks/jobs/physics_lift.sh")
    assert sorted(logs) == ["s2-c1-xml-physics-s0", "s2-c1-xml-physics-s1"]
    for seed in (0, 1):
        assert (
            f"--scenario s2 --seed {seed} --timestep none --max-contact-points none --epochs 8"
            in logs[f"s2-c1-xml-physics-s{seed}"]
        )


def test_epoch_profile_job_profiles_on_the_timestep_it_is_given(tmp_path):
    fake = _echoing_python(tmp_path)
    given = _helper("TIMESTEP=0.008 bash benchmarks/jobs/epoch_profile.sh", tmp_path / "a", fake)
    assert "--compute-dtype float32 --timestep 0.008 --out " in given.stdout, given
    default = _helper("bash benchmarks/jobs/epoch_profile.sh", tmp_path / "b", fake)
    assert "epoch_profile.py" in default.stdout and "--timestep" not in default.stdout
