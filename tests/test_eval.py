"""eval.py on CPU with PointReach: Table I arithmetic, a real run evaluated, chunking, plots,
clean failures. One tiny run is trained in this process with train.main (tmp JAX cache);
the MJX Fetch env is never built here."""

from __future__ import annotations

import contextlib
import dataclasses
import importlib.util
import io
import json
import shutil
from pathlib import Path

import jax
import numpy as np
import pytest

from ddpg_jax import evaluation, resources, trained
from ddpg_jax import run as run_lib
from ddpg_jax import spec as spec_lib

ROOT = Path(__file__).resolve().parents[1]


def _load(name: str, path: Path):
    spec = importlib.util.spec_from_file_location(name, path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


train_cli = _load("train_cli_for_eval", ROOT / "train.py")
eval_cli = _load("eval_cli", ROOT / "eval.py")

POINT = [
    "--env", "point",
    "--hidden-sizes", "16", "16",
    "--num-envs", "4",
    "--n-cycles", "1",
    "--n-batches", "2",
    "--batch-size", "16",
    "--buffer-size", "1000",
    "--eval-episodes", "4",
    "--epochs", "1",
]  # fmt: skip
TIMING = ("episodes_per_s", "eval_seconds", "compile_seconds", "time", "chunk", "chunks")


def _capture(main, args) -> tuple[int, str, str]:
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main([str(a) for a in args])
    return code, out.getvalue(), err.getvalue()


def evaluate(*args) -> tuple[int, str, str]:
    return _capture(eval_cli.main, args)


def snapshot(path: Path) -> dict:
    return {
        str(p.relative_to(path)): (p.stat().st_size, p.stat().st_mtime_ns)
        for p in sorted(path.rglob("*"))
        if p.is_file()
    }


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory) -> Path:
    base = tmp_path_factory.mktemp("eval")
    run_dir = base / "point-run"
    cache = base / "jax_cache"
    code, _, err = _capture(
        train_cli.main, [*POINT, "--run-dir", run_dir, "--jax-cache-dir", cache]
    )
    assert code == 0, err
    return run_dir


# ------------------------------------------------------------ arithmetic


def test_wilson_interval_matches_hand_computed_values():
    low, high = evaluation.wilson_interval(50, 100)
    # p = 0.5, z^2/n = 0.0384146: centre 0.5, half 1.959964/1.0384146 * sqrt(0.0025 + 0.00009604)
    assert low == pytest.approx(0.403832, abs=1e-6) and high == pytest.approx(0.596168, abs=1e-6)
    low, high = evaluation.wilson_interval(0, 10)
    # p = 0: upper = (z^2/n) / (1 + z^2/n) = 0.3841459 / 1.3841459
    assert low == 0.0 and high == pytest.approx(0.277533, abs=1e-6)
    low, high = evaluation.wilson_interval(10, 10)
    assert high == 1.0 and low == pytest.approx(1 - 0.277533, abs=1e-6)
    with pytest.raises(ValueError):
        evaluation.wilson_interval(1, 0)


def test_table_columns_partition_the_episodes():
    rng = np.random.default_rng(0)
    n = 1000
    success = rng.random(n) < 0.6
    collided = ~success & (rng.random(n) < 0.3)
    outcomes = {"is_success": success.astype(np.float32), "collided": collided.astype(np.float32)}
    s2 = evaluation.outcome_table(outcomes, has_obstacle=True)
    total = sum(s2[c]["percent"] for c in evaluation.COLUMNS)
    assert total == pytest.approx(100.0)
    assert s2["success"]["count"] == success.sum() and s2["collision"]["count"] == collided.sum()
    for column in evaluation.COLUMNS:
        low, high = s2[column]["ci95"]
        assert low <= s2[column]["percent"] <= high
    s1 = evaluation.outcome_table(outcomes, has_obstacle=False)
    assert s1["collision"] is None
    assert s1["success"]["percent"] + s1["failed_to_reach"]["percent"] == pytest.approx(100.0)


def test_paper_rows_match_each_case():
    assert evaluation.paper_row(("s2", "sparse")) == {
        "success": 71.844,
        "failed_to_reach": 9.618,
        "collision": 18.538,
    }
    assert evaluation.paper_row(("s1", "dense"))["collision"] is None
    assert evaluation.paper_row(None) is None
    for values in evaluation.PAPER_TABLE.values():
        assert sum(v for v in values if v is not None) == pytest.approx(100.0, abs=0.01)
    column = evaluation.proportion(50, 100)
    record = {
        "run_dir": "runs/x",
        "scenario": "s2",
        "reward": "dense",
        "env": "fetch",
        "checkpoint_epoch": 3,
        "episodes": 100,
        "success": column,
        "failed_to_reach": column,
        "collision": evaluation.proportion(0, 100),
        "mean_final_distance": 0.1,
        "episodes_per_s": 10.0,
        "paper": evaluation.paper_row(("s2", "dense")),
    }
    table = evaluation.markdown_table([record], compare_paper=True)
    assert "| paper (Table I) | s2 dense | - | 100000 | 16.477 | 83.271 | 0.252 |" in table
    assert "50.000 [40.383, 59.617]" in table


def test_the_case_column_names_the_s2_shaping_a_run_adds_to_the_paper():
    s2 = spec_lib.build_spec({"scenario": "s2", "collision_penalty": 3.0})
    assert evaluation.shaping_of(s2) == {
        "collision_penalty": 3.0,
        "obstacle_clearance": 0.03,
        "obstacle_block_clearance": 0.015,
        "obstacle_ghost": False,
    }
    assert evaluation.shaping_of(spec_lib.build_spec({"scenario": "s1"})) == {}
    record = _record("c3", 0, 90, collision=2) | evaluation.shaping_of(s2)
    case = "s2 sparse, C=3, clearance 0.03 m, block clearance 0.015 m"
    assert f"| c3 | {case} | 5 |" in evaluation.markdown_table([record])
    record |= {"collision_penalty": 0.0, "obstacle_clearance": 0.0, "obstacle_block_clearance": 0}
    assert "| c3 | s2 sparse, clearance 0 m | 5 |" in evaluation.markdown_table([record])
    ghost_spec = spec_lib.build_spec({"scenario": "s2", "obstacle_ghost": True})
    assert not ghost_spec.obstacle_is_solid and s2.obstacle_is_solid
    assert not evaluation.comparable_to_paper(ghost_spec) and evaluation.comparable_to_paper(s2)
    assert evaluation.comparable_to_paper(spec_lib.build_spec({"scenario": "s1"}))
    table = evaluation.outcome_table(
        {"is_success": np.ones(4), "collided": np.zeros(4)}, ghost_spec.obstacle_is_solid
    )
    assert table["collision"] is None  # not measured, so not a 0%
    ghost = record | {"obstacle_ghost": True}  # a run still in its ghost phase
    assert "| c3 | s2 sparse, clearance 0 m, ghost obstacle (not S2) | 5 |" in (
        evaluation.markdown_table([ghost])
    )
    older = _record("old", 0, 90, collision=2)  # an eval.json from before the fields
    assert "| old | s2 sparse | 5 |" in evaluation.markdown_table([older])
    # The reach term (not in the paper) is named in either scenario when on.
    reach = spec_lib.build_spec({"scenario": "s1", "reward": "dense", "c_reach": 0.5})
    assert evaluation.shaping_of(reach) == {"c_reach": 0.5}
    assert evaluation.shaping_of(spec_lib.build_spec({"scenario": "s1", "reward": "dense"})) == {}
    assert "c_reach" not in evaluation.shaping_of(s2)
    reach_record = _record("r", 0, 90) | {"scenario": "s1", "reward": "dense", "c_reach": 0.5}
    assert "| r | s1 dense, reach term 0.5 | 5 |" in evaluation.markdown_table([reach_record])
    paper = evaluation.markdown_table([reach_record | {"paper": {"success": 36.03,
        "failed_to_reach": 63.97, "collision": None}}], compare_paper=True)  # fmt: skip
    assert "| paper (Table I) | s1 dense | - | 100000 | 36.030 |" in paper  # the paper's case
    # On, it is another configuration (off, it is none: the digest test below).
    off = spec_lib.build_spec({"scenario": "s1", "reward": "dense"})
    assert evaluation.config_digest(reach) != evaluation.config_digest(off)


def _record(run, seed, success, digest="abc", collision=None, episodes=100):
    fail = 100 - success - (collision or 0)
    return {
        "run_dir": f"runs/{run}", "scenario": "s2", "reward": "sparse", "env": "fetch",
        "checkpoint_epoch": 5, "episodes": episodes, "seed": 0, "train_seed": seed,
        "config_digest": digest, "mean_final_distance": 0.01, "episodes_per_s": 1.0,
        "success": evaluation.proportion(success, 100),
        "failed_to_reach": evaluation.proportion(fail, 100),
        "collision": None if collision is None else evaluation.proportion(collision, 100),
    }  # fmt: skip


def test_seed_summaries_average_runs_that_differ_only_in_seed():
    records = [
        _record("a", 0, 90, collision=4),
        _record("b", 1, 92, collision=2),
        _record("c", 2, 94, collision=3),
        _record("other-config", 3, 10, digest="xyz", collision=0),
        _record("a", 0, 90, collision=4),  # the same run twice counts once
        {**_record("old", 4, 50, collision=0), "config_digest": None},  # pre-digest eval.json
        _record("fewer-episodes", 5, 50, episodes=10, collision=0),
    ]
    (summary,) = evaluation.seed_summaries(records)
    assert summary["runs"] == ["a", "b", "c"] and summary["train_seeds"] == [0, 1, 2]
    assert summary["n"] == 3 and summary["episodes"] == 100
    assert summary["success"] == {"mean": 92.0, "sd": 2.0, "min": 90.0, "max": 94.0}
    assert summary["collision"]["mean"] == pytest.approx(3.0)
    assert summary["collision"]["sd"] == pytest.approx(1.0)
    assert summary["epochs"] == [5, 5, 5] and summary["copies_left_out"] == []
    table = evaluation.markdown_table(records[:3])
    assert "| mean ± sd (min-max) of 3 runs (seeds 0, 1, 2) | s2 sparse | 5 | 100 each |" in table
    assert "92.000 ± 2.000 (90.000-94.000)" in table
    # One seed's copies, or S1 records (no collision column), give no / an n/a column.
    assert evaluation.seed_summaries([_record("a", 0, 90), _record("a2", 0, 91)]) == []
    (s1,) = evaluation.seed_summaries([_record("a", 0, 90), _record("b", 1, 91)])
    assert s1["collision"] is None and evaluation.summary_row(s1)[6] == "n/a"


def test_a_seed_copied_under_another_run_dir_counts_once_at_its_latest_epoch():
    # A copy of seed 0's run, and seed 0 resumed further, beside seed 1: n is 2, not 3.
    copy = _record("a-copy", 0, 90)
    resumed = {**_record("a-resumed", 0, 96), "checkpoint_epoch": 9}
    for records in ([_record("a", 0, 90), copy, _record("b", 1, 60)],
                    [_record("a", 0, 90), resumed, copy, _record("b", 1, 60)]):  # fmt: skip
        (summary,) = evaluation.seed_summaries(records)
        assert summary["n"] == 2 and summary["train_seeds"] == [0, 1]
    assert summary["runs"] == ["a-resumed", "b"] and summary["epochs"] == [9, 5]
    assert sorted(summary["copies_left_out"]) == ["a", "a-copy"]
    assert summary["success"]["mean"] == 78.0
    assert summary["success"]["sd"] == pytest.approx(25.4558, abs=1e-4)  # sd of (96, 60)
    row = evaluation.summary_row(summary)
    assert row[0].endswith("same-seed copies left out: a, a-copy") and row[2] == "9, 5"


# ------------------------------------------------------------ a real run


def test_band_split_counts_success_within_each_target_band():
    success = np.array([1, 0, 1, 1, 0, 0, 1], np.float32)
    band = np.array([0, 0, 0, 2, 2, 2, 0])
    rows = evaluation.band_split(success, band, ("table", "low", "high"))
    assert [(r["band"], r["episodes"]) for r in rows] == [("table", 4), ("low", 0), ("high", 3)]
    assert rows[0]["success"]["count"] == 3 and rows[0]["success"]["percent"] == 75.0
    assert rows[1]["success"] is None  # no episode in the band
    assert rows[2]["success"]["count"] == 1
    assert rows[2]["success"]["percent"] == pytest.approx(100 / 3)
    note = evaluation.band_note({"by_target_band": rows})
    assert note == "success by target: table 75.00% of 4; low: none; high 33.33% of 3"
    assert evaluation.band_note({}) is None


def test_eval_writes_json_and_markdown_and_leaves_checkpoints_alone(run_dir):
    before = snapshot(run_dir / "checkpoints")
    code, out, err = evaluate("--run", run_dir, "--episodes", 100, "--chunk", 64, "--compare-paper")
    assert code == 0, err
    assert snapshot(run_dir / "checkpoints") == before
    record = json.loads((run_dir / "eval.json").read_text())
    for key in ("success", "failed_to_reach", "collision", "mean_final_distance",
                "episodes_per_s", "episodes", "checkpoint_epoch", "seed", "paper"):  # fmt: skip
        assert key in record, key
    assert record["episodes"] == 100 and record["checkpoint_epoch"] == 1
    assert record["collision"] is None and record["paper"] is None  # PointReach: no case
    assert "by_target_band" not in record and "success by target" not in out  # no bands
    assert "chunk 2/2 done" in err  # progress as lines when stderr is not a terminal
    # Said before the compile; 100 at most 64 a chunk are two chunks of 50, not 64 + 28 padding.
    assert f"{run_dir}: epoch 1, 100 episodes in 2 chunks of 50; compiling the unroll\n" in err
    assert record["chunk"] == 50 and record["chunks"] == 2
    for column in ("success", "failed_to_reach"):
        value = record[column]
        assert 0 <= value["ci95"][0] <= value["percent"] <= value["ci95"][1] <= 100
    assert record["success"]["count"] + record["failed_to_reach"]["count"] == 100
    assert record["mean_final_distance"] >= 0 and record["episodes_per_s"] > 0
    markdown = (run_dir / "eval.md").read_text()
    assert markdown.startswith("| run | case |") and "| point-run | point | 1 | 100 |" in markdown
    assert "| point-run | point | 1 | 100 |" in out and "paper (Table I)" in out


def test_chunking_does_not_change_the_numbers(run_dir):
    policy = trained.load_policy(run_dir)
    one = evaluation.evaluate_policy(policy, 100, seed=3, chunk=100)
    three = evaluation.evaluate_policy(policy, 100, seed=3, chunk=40)  # 3 of 34: 2 dropped
    assert three["chunks"] == 3 and three["chunk"] == 34 and one["chunks"] == 1
    strip = lambda r: {  # noqa: E731
        k: v for k, v in r.items() if k not in (*TIMING, "mean_final_distance")
    }
    assert strip(one) == strip(three)  # counts and intervals: identical
    # Each episode is the same one in both; XLA may round a float32 matmul of another batch
    # size differently in the last bit, so the mean distance agrees to float32 precision.
    assert one["mean_final_distance"] == pytest.approx(three["mean_final_distance"], rel=1e-6)
    other = evaluation.evaluate_policy(policy, 100, seed=4, chunk=100)
    assert other["mean_final_distance"] != one["mean_final_distance"]  # fresh episodes per seed


def test_chunks_are_as_few_as_the_limit_allows_and_of_equal_size():
    cases = {(10_000, 8192): 5000, (100_000, 25_000): 25_000, (100_000, 8192): 7693,
             (7, 25_000): 7, (1, 1): 1, (9, 2): 2}  # fmt: skip
    for (episodes, limit), size in cases.items():
        assert evaluation.chunk_size(episodes, limit) == size, (episodes, limit)
    for episodes in range(1, 60):
        for limit in range(1, 20):
            size = evaluation.chunk_size(episodes, limit)
            chunks = -(-episodes // size)
            assert size <= limit and chunks == -(-episodes // limit)  # no extra unroll
            assert 0 <= chunks * size - episodes < chunks  # under one padded episode each


def test_episodes_with_an_undone_physics_step_are_counted_and_said(run_dir):
    policy = trained.load_policy(run_dir).with_env_config(unstable_prob=0.4)
    result = evaluation.evaluate_policy(policy, 20, chunk=8)
    assert 0 < result["physics_unstable"] <= 20 and result["episodes"] == 20
    counted = sum(result[c]["count"] for c in ("success", "failed_to_reach"))
    assert counted == 20  # every episode keeps its final outcome; none is dropped
    note = evaluation.unstable_note(result)
    assert note.startswith(f"{result['physics_unstable']} of 20 episodes had a non-finite")
    assert evaluation.unstable_note({"episodes": 20, "physics_unstable": 0}) is None


def test_several_runs_give_one_table(run_dir, tmp_path):
    copy = tmp_path / "copy"
    shutil.copytree(run_dir, copy)
    code, out, err = evaluate("--run", run_dir, "--run", copy, "--episodes", 20)
    assert code == 0, err
    rows = [line for line in out.splitlines() if line.startswith("| ")]
    assert len(rows) == 3 and rows[1].startswith("| point-run") and rows[2].startswith("| copy")


def test_runs_of_two_seeds_get_a_summary_row_and_reuse_reads_eval_json(
    run_dir, tmp_path, monkeypatch
):
    other = tmp_path / "point-seed1"
    cache = run_dir.parent / "jax_cache"
    code, _, err = _capture(
        train_cli.main, [*POINT, "--seed", 1, "--run-dir", other, "--jax-cache-dir", cache]
    )
    assert code == 0, err
    code, out, err = evaluate("--run", run_dir, "--run", other, "--episodes", 30)
    assert code == 0, err
    summary = [line for line in out.splitlines() if line.startswith("| mean ± sd")]
    assert len(summary) == 1 and "of 2 runs (seeds 0, 1) | point | 1 | 30 each |" in summary[0]
    records = [json.loads((d / "eval.json").read_text()) for d in (run_dir, other)]
    assert [r["train_seed"] for r in records] == [0, 1]
    assert records[0]["config_digest"] == records[1]["config_digest"]

    before = [snapshot(d) for d in (run_dir, other)]
    with monkeypatch.context() as patch:  # a reused evaluation neither builds an env nor restores
        patch.setattr(trained, "load_policy", lambda *a, **k: pytest.fail("policy loaded"))
        code, again, err = evaluate("--reuse", "--run", run_dir, "--run", other, "--episodes", 30)
    assert code == 0, err
    assert (
        again.count("from its eval.json") == 2 and [snapshot(d) for d in (run_dir, other)] == before
    )
    table = lambda text: [line for line in text.splitlines() if line.startswith("| ")]  # noqa: E731
    assert table(again) == table(out)
    # Another episode count does not match the stored evaluation: evaluated afresh.
    code, fresh, err = evaluate("--reuse", "--run", other, "--episodes", 20)
    assert code == 0 and "from its eval.json" not in fresh and "20 episodes in" in fresh


def test_plot_writes_a_png(run_dir, tmp_path):
    out = tmp_path / "curves.png"
    code, _, err = evaluate("--plot", out, "--run", run_dir, "--run", run_dir, "--x", "env_steps")
    assert code == 0, err
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    code, _, err = evaluate("--plot", tmp_path / "w.png", "--run", run_dir, "--x", "wall_time")
    assert code == 0 and (tmp_path / "w.png").stat().st_size > 1000


def test_plot_labels_name_the_reach_term_as_the_table_does():
    from ddpg_jax import plots

    trained_dir = ROOT / "benchmarks" / "trained"
    reach = trained_dir / "s1-dense-reach1-2048envs-default"
    assert plots.run_label(reach) == f"s1 dense, reach term 1 ({reach.name})"
    assert "| s1 dense, reach term 1 |" in evaluation.markdown_table(
        [json.loads((reach / "eval.json").read_text())]
    )
    plain = trained_dir / "s1-dense-2048envs-default"
    assert plots.run_label(plain) == f"s1 dense ({plain.name})"


def test_an_overlay_has_one_legend_under_its_panels_hiding_no_curve():
    from ddpg_jax import plots

    columns = {c: [0.0, 0.5, 1.0] for c in ("env_steps", *(p[0] for p in plots.PANELS))}
    curves = [{"label": f"run {i} with a long label", "columns": columns} for i in range(5)]
    fig = plots.figure(curves, x="env_steps", layout="overlay")
    fig.canvas.draw()
    (legend,) = fig.legends
    assert [t.get_text() for t in legend.get_texts()] == [c["label"] for c in curves]
    assert all(not ax.get_legend() for ax in fig.axes)
    box = legend.get_window_extent()
    for ax in fig.axes:  # the legend sits below every panel, tick labels included
        assert box.y1 < ax.get_tightbbox().y0
    assert box.y0 >= 0
    rows = plots.figure(curves[:2], x="env_steps", layout="rows")
    assert not rows.legends and all(not ax.get_legend() for ax in rows.axes)
    assert rows.axes[3].get_title() == "test success rate: run 1 with a long label"
    one = plots.figure(curves[:1], x="env_steps", layout="rows")  # one row names its run too
    assert one.axes[0].get_title() == "test success rate: run 0 with a long label"
    import matplotlib.pyplot as plt

    for drawn in (fig, rows, one):
        plt.close(drawn)


# ------------------------------------------------------------ failures


def _fails(args, message):
    code, out, err = evaluate(*args)
    assert code != 0
    assert err.count("\n") == 1 and err.startswith("error: ") and message in err, err


def test_missing_run_dir_fails_cleanly(tmp_path):
    _fails(["--run", tmp_path / "nope", "--episodes", 10], "no such run directory")
    _fails(["--run", tmp_path, "--episodes", 10], "no config.json")
    _fails(["--plot", tmp_path / "p.png", "--run", tmp_path / "nope"], "no such run directory")


@pytest.mark.parametrize(
    "args, message",
    [
        (["--episodes", 0], "--episodes must be a positive int"),
        (["--episodes", -5], "--episodes must be a positive int"),
        (["--chunk", 0], "--chunk must be a positive int"),
        (["--episodes", "abc"], "--episodes"),
    ],
)
def test_bad_counts_fail_cleanly(run_dir, args, message):
    _fails(["--run", run_dir, *args], message)


@pytest.mark.parametrize(
    "args, message",
    [
        (["--no-mjx"], "--no-mjx applies to --backend gymnasium only"),
        (["--video-episodes", 2], "--video-episodes applies to --video only"),
        (["--video-size", "64x48"], "--video-size applies to --video only"),
        (["--x", "env_steps"], "--x applies to --plot only"),
        (["--layout", "rows"], "--layout applies to --plot only"),
        (["--plot", "p.png", "--video", "v.mp4"], "--plot and --video are two jobs"),
    ],
)
def test_a_flag_of_another_job_is_refused_not_ignored(run_dir, args, message):
    """--no-mjx without --backend gymnasium started the default 10^5-episode MJX
    evaluation; --plot with --video wrote the plot and dropped the video."""
    _fails(["--run", run_dir, *args], message)


@pytest.mark.skipif(jax.default_backend() != "cpu", reason="the CPU cost check")
def test_a_long_fetch_evaluation_on_cpu_is_refused_with_its_cost(tmp_path):
    """10^5 Fetch episodes (the default) take hours on CPU; eval.py says so at once
    and names a size that finishes, instead of running silently (nothing is built)."""
    committed = Path(__file__).parent.parent / "benchmarks" / "trained"
    fetch_run = tmp_path / "s1"
    shutil.copytree(committed / "s1-sparse-2048envs", fetch_run)
    code, out, err = evaluate("--run", fetch_run)
    assert code == 2 and err.count("\n") == 1 and out == "", err
    assert "No GPU/TPU found" in err and "100,000 episodes are 10,000,000 env steps" in err
    assert "pass --episodes 1000" in err and "--allow-slow-cpu" in err
    assert not (fetch_run / "eval.json").exists()
    # Priced at the measured CPU evaluation (RESULTS.md): 1000 S2 episodes took 152 s
    # on 0.008 s x 5 substeps; this run's scene-file physics has 8, and
    # its 1000 episodes took 3 min 10 s.
    assert 120 < resources.estimate_cpu_eval_seconds(1, 1000 * 100) < 180
    _, xml_spec = trained.read_run_spec(fetch_run)
    _, five_substep_spec = trained.read_run_spec(committed / "s2-sparse-penalty1-2048envs")
    assert resources.eval_cost_steps(five_substep_spec, 1000) == 1000 * 100
    assert resources.eval_cost_steps(xml_spec, 1000) == 1000 * 100 * 8 / 5
    assert 170 < resources.estimate_cpu_eval_seconds(1, resources.eval_cost_steps(xml_spec, 1000)) < 230  # fmt: skip
    assert "~4.1 hours at ~688 env-steps/s (~1,100 on 5 substeps a step" in err
    assert "--episodes 1000 (~3 min)" in err  # as train.py's notice offers it
    assert [resources.duration(s) for s in (90, 600, 9000, 280_000)] == [
        "90 s",
        "10 min",
        "2.5 hours",
        "78 hours",
    ]
    # An evaluation that --reuse serves from eval.json costs nothing: not refused.
    stored = tmp_path / "s2"
    shutil.copytree(committed / "s2-sparse-penalty1-2048envs", stored)
    code, out, err = evaluate("--run", stored, "--reuse")
    assert code == 0 and "from its eval.json" in out, err


def test_epoch_picks_a_kept_checkpoint_and_an_unkept_one_fails_cleanly(run_dir, tmp_path):
    longer = tmp_path / "longer"
    shutil.copytree(run_dir, longer)
    cache = run_dir.parent / "jax_cache"
    code, _, err = _capture(
        train_cli.main, ["--resume", longer, "--epochs", 2, "--jax-cache-dir", cache]
    )
    assert code == 0, err
    code, out, err = evaluate("--run", longer, "--episodes", 20)
    assert code == 0 and "epoch 2," in out, err
    last = json.loads((longer / "eval.json").read_text())
    code, out, err = evaluate("--run", longer, "--episodes", 20, "--epoch", 1)
    assert code == 0 and "epoch 1," in out, err
    first = json.loads((longer / "eval.json").read_text())
    assert (first["checkpoint_epoch"], last["checkpoint_epoch"]) == (1, 2)
    # Epoch 1 of the longer run is the fixture's run: the same policy, the same numbers.
    assert (
        evaluation.evaluate_policy(trained.load_policy(longer, 1), 20)["success"]
        == (evaluation.evaluate_policy(trained.load_policy(run_dir), 20)["success"])
    )
    code, out, err = evaluate("--run", longer, "--episodes", 20, "--epoch", 1, "--reuse")
    assert code == 0 and "epoch 1, from its eval.json" in out, err
    _fails(["--run", longer, "--episodes", 20, "--epoch", 3], "no checkpoint of epoch 3")
    _fails(["--run", longer, "--episodes", 20, "--epoch", 3], "kept: [1, 2]")
    # eval.json still holds epoch 1's record once that checkpoint is gone: --reuse refuses too.
    shutil.rmtree(longer / "checkpoints" / "1")
    _fails(["--run", longer, "--episodes", 20, "--epoch", 1, "--reuse"], "kept: [2]")
    _fails(["--run", longer, "--episodes", 20, "--epoch", 1], "kept: [2]")


def test_missing_and_corrupt_checkpoints_fail_cleanly(run_dir, tmp_path):
    empty = tmp_path / "empty"
    shutil.copytree(run_dir, empty)
    shutil.rmtree(empty / "checkpoints")
    _fails(["--run", empty, "--episodes", 10], "holds no checkpoint")
    assert not (empty / "checkpoints").exists()  # not created by the read-only open

    corrupt = tmp_path / "corrupt"
    shutil.copytree(run_dir, corrupt)
    for path in (corrupt / "checkpoints").rglob("*"):
        if path.is_file() and "state" in path.parts:
            path.write_bytes(b"garbage")
    _fails(["--run", corrupt, "--episodes", 10], "cannot restore the checkpoint")


def test_checkpoint_of_another_observation_size_fails_cleanly(run_dir, tmp_path):
    stale = tmp_path / "stale"
    shutil.copytree(run_dir, stale)
    config = json.loads((stale / "config.json").read_text())
    config["env_sizes"]["observation_size"] = 3
    (stale / "config.json").write_text(json.dumps(config))
    _fails(["--run", stale, "--episodes", 10], "was trained on an env of sizes")

    # config.json describes a 3-D env consistently, but the checkpoint holds 2-D networks.
    other = tmp_path / "other"
    shutil.copytree(run_dir, other)
    config = json.loads((other / "config.json").read_text())
    config["spec"]["env_config"]["dim"] = 3
    for name in ("observation_size", "goal_size", "action_size"):
        config["env_sizes"][name] = 3
    (other / "config.json").write_text(json.dumps(config))
    _fails(["--run", other, "--episodes", 10], "cannot restore the checkpoint")


def test_a_loaded_policy_moves_to_another_env_config_and_keeps_its_weights():
    """PolicyCheckpoint.with_env_config: what policy_physics / collision_anatomy use."""
    policy = trained.load_policy(ROOT / "benchmarks" / "trained" / "s2-sparse-penalty1-2048envs")
    assert policy.env.config.obstacle_clearance == 0.0  # as trained
    moved = policy.with_env_config(obstacle_clearance=0.03, timestep=0.005)
    assert moved.env.config.obstacle_clearance == 0.03 and moved.env.n_substeps == 8
    assert moved.spec.env_config == {
        **policy.spec.env_config,
        "obstacle_clearance": 0.03,
        "timestep": 0.005,
    }
    assert moved.actor_params is policy.actor_params and moved.normalizer is policy.normalizer
    assert policy.env.config.obstacle_clearance == 0.0  # the original is untouched
    with pytest.raises(ValueError, match="obstacle_clearance must be finite and >= 0"):
        policy.with_env_config(obstacle_clearance=-0.01)


def test_the_committed_trained_run_loads_as_the_readme_uses_it():
    """benchmarks/trained/s1-sparse-2048envs: its checkpoint restores into today's env.

    A change of the observation layout, the networks or the checkpoint format
    that breaks the README's evaluation commands fails here (no compile).
    """
    policy = trained.load_policy(ROOT / "benchmarks" / "trained" / "s1-sparse-2048envs")
    assert policy.epoch == 7
    assert (policy.spec.env_config["scenario"], policy.spec.env_config["reward"]) == (
        "s1",
        "sparse",
    )
    assert policy.spec.ddpg.num_envs == 2048 and policy.spec.ddpg.n_batches == 2000
    # Its config.json predates max_contact_points: it is rebuilt uncapped, on
    # the physics it was trained on (the XML's 0.005 s x 8), not on today's defaults.
    assert policy.env.config.max_contact_points is None and policy.env.n_substeps == 8
    mean = policy.normalizer.mean
    assert mean["observation"].shape == (25,) and mean["goal"].shape == (3,)  # the S1 layout
    std = np.asarray(policy.normalizer.std["observation"])
    assert not np.allclose(std, 1.0) and not np.allclose(mean["observation"], 0.0)  # trained
    assert all(np.isfinite(np.asarray(m)).all() for m in mean.values())
    # What eval.py says before compiling 10^4 of its episodes on this CPU: two chunks of
    # 5000 (not 8192 and 1808 padded to 8192) and the CPU's estimate, 8 substeps priced.
    seconds = resources.estimate_cpu_eval_seconds(1, 10_000 * 100 * 8 / 5)
    assert eval_cli.start_line(policy, 10_000, 8192) == (
        f"{policy.run_dir}: epoch 7, 10,000 episodes in 2 chunks of 5,000; compiling the "
        f"unroll (~{resources.duration(seconds)} on this CPU, compile included)"
    )


def test_config_digest_of_runs_from_before_the_curriculum_is_unchanged():
    """eval.json files written before RunSpec had a curriculum keep grouping with new ones."""
    for name in ("s2-sparse-penalty1-2048envs", "s2-sparse-penalty3-2048envs"):
        run_dir = ROOT / "benchmarks" / "trained" / name
        spec = spec_lib.RunSpec.from_dict(json.loads((run_dir / "config.json").read_text())["spec"])
        stored = json.loads((run_dir / "eval.json").read_text())["config_digest"]
        assert evaluation.config_digest(spec) == stored
        scheduled = dataclasses.replace(spec, curriculum=((5, {"collision_penalty": 3.0}),))
        assert evaluation.config_digest(scheduled) != stored
        ghost = dataclasses.replace(spec, env_config={**spec.env_config, "obstacle_ghost": True})
        assert evaluation.config_digest(ghost) != stored
        # A run of today, which stores c_reach = 0 (no reach term), groups with these.
        no_reach = dataclasses.replace(spec, env_config={**spec.env_config, "c_reach": 0.0})
        assert evaluation.config_digest(no_reach) == stored


def test_the_committed_reach_term_pair_differs_in_the_reach_term_alone():
    """README's "the same seed, preset and physics, the reach term the only
    difference": the committed v52 / v53 S1 dense runs, config against config."""
    trained_dir = ROOT / "benchmarks" / "trained"
    specs, stored = {}, {}
    for name in ("s1-dense-2048envs-default", "s1-dense-reach1-2048envs-default"):
        specs[name] = trained.read_run_spec(trained_dir / name)[1]
        stored[name] = json.loads((trained_dir / name / "eval.json").read_text())
        assert evaluation.config_digest(specs[name]) == stored[name]["config_digest"]
        assert stored[name]["episodes"] == 100_000 and stored[name]["checkpoint_epoch"] == 10
    plain, reach = specs.values()
    assert reach.env_config["c_reach"] == 1.0 and plain.env_config.get("c_reach", 0.0) == 0.0
    assert dataclasses.replace(reach, env_config={**reach.env_config, "c_reach": 0.0}) == (
        dataclasses.replace(plain, env_config={**plain.env_config, "c_reach": 0.0})
    )
    assert stored["s1-dense-reach1-2048envs-default"]["c_reach"] == 1.0
    assert "c_reach" not in stored["s1-dense-2048envs-default"]


@pytest.mark.parametrize(
    "base, run, changed",
    [
        ("s1-dense-reach1-2048envs-default", "s1-dense-reach1-2048envs-default-epoch25", {}),
        ("s2-dense-2048envs-default-epoch5", "s2-dense-2048envs-default-epoch15", {}),
        ("s2-dense-2048envs-default-epoch15", "s2-dense-reach1-2048envs-default", {"c_reach": 1.0}),
    ],
)
def test_a_committed_dense_run_is_its_base_run_trained_on_and_gives_the_readme_row(
    base, run, changed
):
    """The README's trained-on dense rows: each run is its base's configuration but for
    its epochs (and ``changed``, the reach term), its eval.json is 10^5 episodes of its
    last checkpoint under that configuration, and the README's row holds its success
    and 95% interval."""
    trained_dir = ROOT / "benchmarks" / "trained"
    before, after = (trained.read_run_spec(trained_dir / name)[1] for name in (base, run))
    expected = dataclasses.replace(
        before, epochs=after.epochs, env_config={**before.env_config, **changed}
    )
    assert after == expected
    stored = json.loads((trained_dir / run / "eval.json").read_text())
    assert stored["episodes"] == 100_000 and stored["config_digest"] == evaluation.config_digest(
        after
    )
    assert stored["checkpoint_epoch"] == run_lib.checkpoint_epoch(trained_dir / run) == after.epochs
    success = stored["success"]
    cell = f"{success['percent']:.2f} [{success['ci95'][0]:.2f}, {success['ci95'][1]:.2f}]"
    assert cell in (ROOT / "README.md").read_text().replace("**", ""), cell


def test_seeds_of_one_gated_curriculum_share_a_digest_whichever_stages_they_began():
    """A seed whose test success never reached the gate is one of the recipe's seeds,
    not a configuration of its own; another schedule is another configuration."""
    spec = spec_lib.build_spec(
        {"scenario": "s2", "epochs": 20, "curriculum": [(5, {"collision_penalty": 3.0}, 0.8)]}
    )
    began = spec_lib.spec_after(spec, 9, gated=True, test_success=0.85)[0]
    assert began.env_config["collision_penalty"] == 3.0 and spec.pending_stages  # the other not
    reseeded = dataclasses.replace(spec, seed=1)
    assert evaluation.config_digest(spec) == evaluation.config_digest(began)
    assert evaluation.config_digest(reseeded) == evaluation.config_digest(began)
    later = dataclasses.replace(spec, curriculum=((5, {"collision_penalty": 3.0}, 0.9),))
    assert evaluation.config_digest(later) != evaluation.config_digest(spec)


@pytest.mark.parametrize(
    "recipe, readme_row",
    [
        (
            "s2-curriculum-gated-2048envs",
            "**97.65 ± 0.94** (96.57-98.20) | 1.63 ± 0.23 | **0.72 ± 0.72**",
        ),
        ("s1-sparse-2048envs-default", "**99.62 ± 0.15** (99.45-99.73) | 0.38 ± 0.15 | n/a"),
    ],
)
def test_the_committed_seeds_of_a_recipe_are_one_configuration_and_give_the_readme_row(
    recipe, readme_row
):
    """The mean ± sd rows rest on committed runs whose seeds 0-2 differ in nothing
    but the seed (one config digest, the one each eval.json was written under), each
    evaluated on 10^5 episodes of its last checkpoint; the README's row is their
    mean ± sd."""
    runs = [ROOT / "benchmarks" / "trained" / (recipe + s) for s in ("", "-s1", "-s2")]
    digests, percents = set(), {"success": [], "failed_to_reach": [], "collision": []}
    for seed, run_dir in enumerate(runs):
        spec = spec_lib.RunSpec.from_dict(json.loads((run_dir / "config.json").read_text())["spec"])
        stored = json.loads((run_dir / "eval.json").read_text())
        assert spec.seed == stored["train_seed"] == seed
        assert stored["config_digest"] == evaluation.config_digest(spec)
        assert stored["episodes"] == 100_000
        assert stored["checkpoint_epoch"] == run_lib.checkpoint_epoch(run_dir)
        digests.add(stored["config_digest"])
        for key, values in percents.items():
            if stored[key] is not None:
                values.append(stored[key]["percent"])
    assert len(digests) == 1
    cells = [f"{np.mean(v):.2f} ± {np.std(v, ddof=1):.2f}" for v in percents.values() if v]
    assert all(cell in readme_row for cell in cells), cells
    assert readme_row in (ROOT / "README.md").read_text()


@pytest.mark.skipif(not Path("/proc/self/status").exists(), reason="reads /proc")
def test_ctrl_c_ends_eval_at_once(run_dir):
    """eval.py leaves SIGINT to the OS: Python's KeyboardInterrupt would wait for
    the chunk in flight (320 s for 2000 Fetch episodes on 2 CPU cores)."""
    import signal
    import subprocess
    import sys
    import time

    def catches_sigint(pid) -> bool:  # SigCgt: the signals with a handler installed
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("SigCgt:"):
                return bool(int(line.split()[1], 16) & (1 << (signal.SIGINT - 1)))
        raise AssertionError("no SigCgt line")

    script = Path(__file__).parent.parent / "eval.py"
    args = ["--run", run_dir, "--episodes", 10**9, "--chunk", 10**6]  # ~20 min on 2 cores
    # Python's own SIGINT handler first, whatever this process passes on (no preexec_fn:
    # forking a threaded process can deadlock).
    launch = (
        "import runpy, signal, sys; signal.signal(signal.SIGINT, signal.default_int_handler); "
        "sys.argv = sys.argv[1:]; runpy.run_path(sys.argv[0], run_name='__main__')"
    )
    process = subprocess.Popen(
        [sys.executable, "-c", launch, script, *map(str, args)],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    try:
        deadline, seen_python_handler = time.monotonic() + 120, False
        while time.monotonic() < deadline and process.poll() is None:
            caught = catches_sigint(process.pid)
            seen_python_handler |= caught
            if seen_python_handler and not caught:
                break  # eval.py's main has handed SIGINT back to the OS
            time.sleep(0.01)
        assert process.poll() is None, process.communicate()
        time.sleep(3)  # into the evaluation
        process.send_signal(signal.SIGINT)
        process.wait(timeout=10)
    finally:
        process.kill()
    assert process.returncode == -signal.SIGINT, process.communicate()
    assert (
        not (run_dir / "eval.json").exists()
        or "1000000000" not in (run_dir / "eval.json").read_text()
    )
