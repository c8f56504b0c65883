"""Arithmetic of the benchmark summaries (no env, no compile)."""

from __future__ import annotations

import json
import os
import sys

import jax
import numpy as np
import pytest

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
from benchmarks.time_to_success import summarize  # noqa: E402


def _row(epoch, success, wall, rate):
    return {
        "epoch": str(epoch),
        "env_steps": str(1000 * epoch),
        "wall_time": str(wall),
        "env_steps_per_s": str(rate),
        "test/is_success": str(success),
    }


def test_time_to_success_picks_the_first_epoch_at_each_level():
    rows = [
        _row(1, 0.1, 50.0, 10.0),
        _row(2, 0.92, 60.0, 100.0),
        _row(3, 0.88, 70.0, 300.0),
        _row(4, 0.97, 80.0, 200.0),
    ]
    s = summarize(rows, [0.5, 0.9, 0.95, 0.99])
    assert s["reached"][0.5] == {"epoch": 2, "env_steps": 2000, "wall_time": 60.0}
    assert s["reached"][0.9]["epoch"] == 2
    assert s["reached"][0.95] == {"epoch": 4, "env_steps": 4000, "wall_time": 80.0}
    assert s["reached"][0.99] is None
    assert s["train_env_steps_per_s"] == 200.0  # median after the compile epoch
    assert s["best_test_success"] == 0.97 and s["final_test_success"] == 0.97


def test_time_to_success_with_a_collision_cap_skips_epochs_that_collide_too_often():
    rows = [_row(1, 0.5, 50.0, 10.0), _row(2, 0.92, 60.0, 100.0), _row(3, 0.91, 70.0, 100.0)]
    for r, c in zip(rows, ["0.01", "0.05", "0.02"], strict=True):
        r["test/collided"] = c
    assert summarize(rows, [0.9])["reached"][0.9]["epoch"] == 2
    assert summarize(rows, [0.9], max_collided=0.03)["reached"][0.9]["epoch"] == 3
    assert summarize(rows, [0.9], max_collided=0.01)["reached"][0.9] is None
    del rows[1]["test/collided"]
    with pytest.raises(ValueError, match="test/collided"):
        summarize(rows, [0.9], max_collided=0.03)


def test_time_to_success_does_not_count_the_ghost_phase(tmp_path):
    """A ghost phase tests S1's task: its epochs are not S2's time to target."""
    from benchmarks.time_to_success import ghost_epochs
    from ddpg_jax import spec as spec_lib

    stage = (2, {"obstacle_ghost": False, "collision_penalty": 3.0}, 0.9)
    spec = spec_lib.build_spec(
        {"scenario": "s2", "epochs": 4, "obstacle_ghost": True, "curriculum": [stage]}
    )
    solid, changes = spec_lib.spec_after(spec, 2, gated=True, test_success=0.95)
    changed = {k: list(v) for k, v in changes.items()}
    config = {"spec": solid.to_dict(), "stages": [{"after_epoch": 2, "changed": changed}]}
    (tmp_path / "config.json").write_text(json.dumps(config))
    assert ghost_epochs(str(tmp_path), [1, 2, 3, 4]) == {1, 2}
    assert ghost_epochs(str(tmp_path / "none"), [1, 2]) == frozenset()
    rows = [_row(1, 0.5, 50.0, 1.0), _row(2, 0.95, 60.0, 1.0), _row(3, 0.6, 70.0, 1.0)]
    rows.append(_row(4, 0.91, 80.0, 1.0))
    assert summarize(rows, [0.9])["reached"][0.9]["epoch"] == 2
    later = summarize(rows, [0.9], not_counted=frozenset({1, 2}))
    assert later["reached"][0.9]["epoch"] == 4 and later["best_test_success"] == 0.91
    assert summarize(rows, [0.9], not_counted=frozenset({1, 2, 3, 4}))["best_test_success"] is None


def test_time_to_success_rejects_an_empty_log():
    with pytest.raises(ValueError):
        summarize([], [0.9])


def test_epoch_profile_splits_a_cycle_into_its_terms():
    from benchmarks.epoch_profile import derive

    # 4096 envs x 100 steps; 1001 updates add 1.0 s over the 1-update epoch.
    d = derive(
        physics_s=3.0,
        rollout_s=3.2,
        cycle_s=4.5,
        cycle_1_batch_s=3.5,
        n_batches=1001,
        env_steps=409_600,
    )
    assert d["update_ms"] == pytest.approx(1.0)
    assert d["updates_s"] == pytest.approx(1.001)
    assert d["rest_s"] == pytest.approx(3.5 - 3.2 - 0.001)
    assert d["training_env_steps_per_s"] == pytest.approx(409_600 / 4.5)
    assert d["pure_env_steps_per_s"] == pytest.approx(409_600 / 3.0)
    single = derive(3.0, 3.2, 3.5, 3.5, n_batches=1, env_steps=100)
    assert single["update_ms"] != single["update_ms"]  # NaN: not measurable from one update


def test_seeds_throughput_compares_s_seeds_with_s_runs_of_one():
    from benchmarks.seeds_throughput import summarise

    rows = summarise(
        [{"seeds": 1, "cycle_s": 2.0}, {"seeds": 3, "cycle_s": 4.0}], env_steps_per_cycle=1000
    )
    assert rows[0]["speedup"] == 1.0 and rows[0]["env_steps_per_s"] == 500.0
    assert rows[1]["speedup"] == pytest.approx(1.5)  # 3 runs of 2 s against one of 4 s
    assert rows[1]["env_steps_per_s"] == pytest.approx(750.0)
    alone = summarise([{"seeds": 2, "cycle_s": 1.0}], env_steps_per_cycle=10)
    assert alone[0]["speedup"] != alone[0]["speedup"]  # NaN without an S = 1 row


def test_seeds_throughput_writes_each_width_as_it_lands(monkeypatch, tmp_path, capsys):
    """A run stopped at a wider S (out of memory, a time limit) keeps the ones before."""
    from benchmarks import seeds_throughput

    seen = []

    def time_seeds(env, config, num_seeds, repeats):  # stand-in: compiling takes minutes
        seen.append(num_seeds)
        if num_seeds == 4:
            raise RuntimeError("out of memory")
        return {"seeds": num_seeds, "compile_s": 9.0, "cycle_s": 0.5 * (1 + num_seeds) / 2}

    monkeypatch.setattr(seeds_throughput, "time_seeds", time_seeds)
    out = tmp_path / "seeds.json"
    flags = ["--num-envs", "4", "--steps", "5", "--n-batches", "3", "--batch-size", "16",
             "--buffer-size", "400", "--n-cycles", "1", "--out", str(out)]  # fmt: skip
    with pytest.raises(RuntimeError, match="out of memory"):
        seeds_throughput.main([*flags, "--seeds", "4", "3", "1", "3"])
    assert seen == [1, 3, 4]  # each width once, narrowest first
    rows = json.loads(out.read_text())["rows"]
    assert [r["seeds"] for r in rows] == [1, 3]
    assert rows[1]["speedup"] == pytest.approx(3 * 0.5 / 1.0)
    assert rows[1]["env_steps_per_s"] == pytest.approx(3 * 4 * 5 / 1.0)
    seeds_throughput.main([*flags, "--seeds", "1", "2"])
    assert "| 2 | 9.0 | 0.750 | 53 | 1.33x |" in capsys.readouterr().out
    assert_one_line_usage_error(seeds_throughput.main, ["--seeds", "0"], capsys, "seeds")


def test_epoch_profile_keeps_each_term_it_measured_when_cut_short(monkeypatch, tmp_path, capsys):
    """Each timing is printed and written to --out as it lands, so a run stopped
    before the last one (a time limit, a crash) keeps what it measured."""
    from benchmarks import epoch_profile

    # The timings are stand-ins (compiling the real ones takes minutes on CPU):
    # physics at 400 env-steps/s, the rollout 0.3 s, the epoch 0.5 s per cycle,
    # then the 1-update epoch fails.
    monkeypatch.setattr(epoch_profile, "measure_mjx", lambda *a, **k: {"env_steps_per_s": 400.0})
    monkeypatch.setattr(epoch_profile, "best_time", lambda fn, repeats: (5.0, 0.3))
    epochs = iter([(9.0, 0.5)])

    def time_epoch(env, config, repeats):
        if config.n_batches == 1:
            raise RuntimeError("cut short")
        return next(epochs)

    monkeypatch.setattr(epoch_profile, "time_epoch", time_epoch)
    out = tmp_path / "profile.json"
    flags = ["--num-envs", "4", "--steps", "5", "--n-batches", "3", "--batch-size", "16",
             "--buffer-size", "400", "--n-cycles", "1", "--out", str(out)]  # fmt: skip
    with pytest.raises(RuntimeError, match="cut short"):
        epoch_profile.main(flags)
    printed = capsys.readouterr().out
    assert [line.split("] ")[1].split()[0] for line in printed.splitlines()] == [
        "physics", "rollout", "epoch"
    ]  # fmt: skip
    partial = json.loads(out.read_text())
    assert partial["complete"] is False and partial["num_envs"] == 4
    assert partial["physics_s"] == pytest.approx(4 * 5 / 400.0)
    assert (partial["rollout_s"], partial["cycle_s"], partial["epoch_compile_s"]) == (0.3, 0.5, 9.0)
    assert "updates_s" not in partial  # needs the 1-update epoch

    epochs = iter([(9.0, 0.5), (7.0, 0.35)])
    monkeypatch.setattr(epoch_profile, "time_epoch", lambda env, config, repeats: next(epochs))
    epoch_profile.main(flags)
    full = json.loads(out.read_text())
    assert full["complete"] is True and full["cycle_1_batch_s"] == 0.35
    assert full["update_ms"] == pytest.approx(1000 * (0.5 - 0.35) / 2)


def test_epoch_profile_resumes_a_partial_one_measuring_only_what_it_lacks(
    monkeypatch, tmp_path, capsys
):
    """``--resume PARTIAL`` keeps the terms the file holds and measures the rest;
    a file of another shape or card, or a complete one, is refused."""
    from benchmarks import epoch_profile

    flags = ["--num-envs", "4", "--steps", "5", "--n-batches", "3", "--batch-size", "16",
             "--buffer-size", "400", "--n-cycles", "1"]  # fmt: skip
    p = epoch_profile.parser("")
    env_config, config = epoch_profile.configs(p, p.parse_args(flags))
    partial = {**epoch_profile.shape(env_config, config), "complete": False,
               "physics_s": 0.05, "rollout_s": 0.3}  # fmt: skip
    path = tmp_path / "partial.json"
    path.write_text(json.dumps(partial))

    def not_again(*a, **k):
        raise AssertionError("a term the partial profile holds was measured again")

    monkeypatch.setattr(epoch_profile, "measure_mjx", not_again)
    monkeypatch.setattr(epoch_profile, "best_time", not_again)
    epochs = iter([(9.0, 0.5), (7.0, 0.35)])  # the full epoch, then the 1-update one
    monkeypatch.setattr(epoch_profile, "time_epoch", lambda env, config, repeats: next(epochs))
    epoch_profile.main([*flags, "--resume", str(path)])
    assert [line.split("] ")[1].split()[0] for line in capsys.readouterr().out.splitlines()
            if line.startswith("[")] == ["epoch"]  # fmt: skip
    full = json.loads(path.read_text())  # written back to the file it resumed
    assert full["complete"] is True and full["resumed_from"] == str(path)
    assert (full["physics_s"], full["rollout_s"], full["cycle_s"]) == (0.05, 0.3, 0.5)
    assert full["rest_s"] == pytest.approx(0.35 - 0.3 - (0.5 - 0.35) / 2)

    assert_one_line_usage_error(
        epoch_profile.main, [*flags, "--resume", str(path)], capsys, "complete already"
    )
    path.write_text(json.dumps({**partial, "device": "NVIDIA H100 80GB HBM3"}))
    assert_one_line_usage_error(
        epoch_profile.main, [*flags, "--resume", str(path)], capsys, "device 'NVIDIA H100"
    )
    path.write_text(json.dumps(partial))
    assert_one_line_usage_error(
        epoch_profile.main, [*flags[:-6], "--resume", str(path)], capsys, "batch_size 16"
    )
    assert_one_line_usage_error(
        epoch_profile.main, [*flags, "--resume", str(tmp_path / "none.json")], capsys, "none.json"
    )
    # Another physics is another shape. A file that predates the physics keys was
    # measured on 0.008 s x 5 with 12 contacts: refused on today's default, taken
    # with --timestep 0.008.
    assert partial["timestep"] is None and partial["max_contact_points"] == 12
    path.write_text(json.dumps(partial))
    assert_one_line_usage_error(
        epoch_profile.main, [*flags, "--timestep", "0.008", "--resume", str(path)], capsys,
        "timestep None (here 0.008)",
    )  # fmt: skip
    older = {k: v for k, v in partial.items() if k not in ("timestep", "max_contact_points")}
    path.write_text(json.dumps(older))
    assert_one_line_usage_error(
        epoch_profile.main, [*flags, "--resume", str(path)], capsys, "timestep 0.008 (here None)"
    )
    assert epoch_profile.resumable(older, {**partial, "timestep": 0.008}) is None


def test_sweep_reports_each_case_and_a_failed_one(tmp_path):
    from benchmarks import sweep

    metrics_dir = tmp_path / "ok"
    metrics_dir.mkdir()
    rows = [_row(1, 0.4, 50.0, 10.0), _row(2, 0.93, 60.0, 100.0)]
    header = ",".join(rows[0])
    lines = [header] + [",".join(r.values()) for r in rows]
    (metrics_dir / "metrics.csv").write_text("\n".join(lines) + "\n")
    ok = sweep.case_row("ok", "--n-batches 5", metrics_dir, 0, [0.5, 0.95])
    assert ok["reached"][0.5]["wall_time"] == 60.0 and ok["reached"][0.95] is None
    assert [c["test/is_success"] for c in ok["curve"]] == [0.4, 0.93]
    assert ok["curve"][1]["wall_time"] == 60.0 and ok["curve"][1]["loss/critic"] is None
    table = sweep.format_table([ok, {"case": "bad", "flags": "-x", "exit": 2}], [0.5, 0.95])
    lines = table.splitlines()
    assert lines[2].startswith("| ok | `--n-batches 5` | 2 | 2,000 | 60 | 93.0 | 93.0 | 60 | - |")
    assert "failed (exit 2)" in lines[3]
    assert all(line.count("|") == lines[0].count("|") for line in lines)


def test_sweep_runs_train_py_and_keeps_going_past_a_bad_case(tmp_path):
    from benchmarks import sweep

    out = tmp_path / "sweep"
    code = sweep.main(["--out-dir", str(out), "--case", "bad", "--batch-size 0"])
    assert code == 1
    assert "batch_size" in (out / "bad.log").read_text()
    assert "failed (exit 2)" in (out / "sweep.md").read_text()
    with pytest.raises(SystemExit):  # the same names again: refused, nothing overwritten
        sweep.main(["--out-dir", str(out), "--case", "bad", "--batch-size 0"])


def assert_one_line_usage_error(main, argv, capsys, message):
    """``main(argv)`` exits with argparse's status 2 and a last line naming ``message``."""
    with pytest.raises(SystemExit) as exit_info:
        main(argv)
    assert exit_info.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()[-1]
    assert "error:" in err and message in err, err


@pytest.mark.parametrize(
    "run_name, flags, message",
    [
        ("", ["--episodes", "0"], "must be positive"),
        ("", ["--timesteps", "-0.01"], "must be positive"),
        ("", ["--timesteps", "0.008", "--variants", "xml"], "not allowed with"),
        ("", ["--variants", "dt0.009"], "invalid choice"),
        ("", ["--clearances", "-0.01"], "must be >= 0"),
        ("", ["--clearances", "0", "--timesteps", "0.008"], "not allowed with"),
        ("missing", [], "no such run directory"),
        ("", [], "holds no run"),  # a directory without a run
    ],
)
def test_policy_physics_rejects_bad_input_in_one_line(tmp_path, capsys, run_name, flags, message):
    from benchmarks import policy_physics

    argv = ["--run", str(tmp_path / run_name), *flags]
    assert_one_line_usage_error(policy_physics.main, argv, capsys, message)


@pytest.mark.parametrize(
    "flags, message",
    [
        (["--expert", "--episodes", "0"], "must be positive"),
        (["--expert", "--obstacle-clearance", "-0.01"], "must be finite and >= 0"),
        (["--expert", "--obstacle-clearance", "0.5"], "must be below obstacle_y_half_span"),
        (["--run", "missing"], "no such run directory"),
    ],
)
def test_collision_anatomy_rejects_bad_input_in_one_line(tmp_path, capsys, flags, message):
    from benchmarks import collision_anatomy

    flags = [str(tmp_path / f) if f == "missing" else f for f in flags]
    assert_one_line_usage_error(collision_anatomy.main, flags, capsys, message)


SMALL_SCENE = """
<mujoco>
  <option timestep="0.005" iterations="4" ls_iterations="8" integrator="implicitfast"
          cone="pyramidal" jacobian="dense"/>
  <worldbody>
    <geom type="plane" size="1 1 0.1"/>
    <body pos="0 0 0.3">
      <joint name="hinge" type="hinge" axis="0 1 0" damping="1"/>
      <geom type="capsule" fromto="0 0 0 0.2 0 0" size="0.02"/>
    </body>
    <body pos="0.4 0 0.1">
      <freejoint/>
      <geom type="box" size="0.03 0.03 0.03" condim="4"/>
    </body>
  </worldbody>
  <actuator><motor joint="hinge" gear="1"/></actuator>
</mujoco>
"""


def test_stage_cost_stages_compose_to_one_mjx_step():
    """The profiled stages are all of mjx.step, in its order: run one after the
    other they give the substep that mjx.step gives (a small scene with the
    Fetch scene's solver options: the pipeline, not the scene, is under test)."""
    import mujoco
    import numpy as np
    from mujoco import mjx

    from benchmarks.stage_cost import stages
    from mjx_fetch import EnvConfig, FetchPickAndPlace

    # The sensor stages that mjx.step also runs are empty in the Fetch scene.
    assert FetchPickAndPlace(EnvConfig(scenario="s2")).mj_model.nsensor == 0
    model = mujoco.MjModel.from_xml_string(SMALL_SCENE)
    data = mujoco.MjData(model)
    data.ctrl[:] = 0.5
    mujoco.mj_step(model, data, nstep=40)  # the box falls onto the plane: contacts
    m = mjx.put_model(model)
    # Only the state is set: every derived field starts at zero, so a stage left
    # out of stages() leaves its outputs at zero and the comparison fails.
    d = mjx.make_data(m).replace(
        qpos=data.qpos, qvel=data.qvel, ctrl=data.ctrl, qacc_warmstart=data.qacc_warmstart
    )

    def composed(d):
        for fn in stages(m).values():
            d = fn(d)
        return d

    a = jax.jit(composed)(d)
    b = jax.jit(lambda d: mjx.step(m, d))(d)
    assert int((a._impl.contact.dist < 0).sum()) > 0
    for name in ("qpos", "qvel", "qacc", "qfrc_constraint"):
        np.testing.assert_allclose(getattr(a, name), getattr(b, name), rtol=1e-5, atol=1e-6)


def test_collision_anatomy_summarises_hand_built_episodes():
    from benchmarks.collision_anatomy import anatomy

    hits = np.zeros((4, 3, 2), bool)  # (T + 1, E, G)
    hits[2:, 1, 0] = True  # episode 1: the palm, from step 2 on
    collided = np.zeros((4, 3))
    collided[2:, 1] = 1.0
    collided[1:, 2] = 1.0  # episode 2: latched at step 1, within that step's substeps
    hits[3, 2, 1] = True  # ... and the finger touches later: not what hit first
    r_o = np.array([[0.3, 0.2, 0.04], [0.3, 0.1, 0.0], [0.3, 0.0, 0.0], [0.3, 0.0, 0.0]])
    grip_block = np.full((4, 3), 0.1)
    grip_block[1, 2] = 0.01  # episode 2 holds the block when it collides
    grip_block[:, 1] = [0.2, 0.02, 0.06, 0.06]  # episode 1 was by it at step 1, 6 cm off at 2
    a = anatomy(hits, collided, r_o, grip_block, ["palm", "r_finger"])
    assert a["episodes"] == 3 and a["collided"] == 2
    assert a["first_geom"] == {"palm": 1, "(within a step)": 1}
    assert a["episodes_touching"] == {"palm": 1, "r_finger": 1}
    assert a["collision_step_quartiles"] == pytest.approx([1.25, 1.5, 1.75])
    assert a["held_at_collision"] == 0.5
    assert a["grip_block_at_collision_quartiles"] == pytest.approx([0.0225, 0.035, 0.0475])
    # episode 1 came within 3 cm before its hit; episode 2, hit at step 1, had only its reset
    assert a["reached_block_before"] == 0.5
    assert a["median_min_r_o_before"] == pytest.approx((0.1 + 0.04) / 2)  # steps before the hit
    assert a["spawn_r_o_below"] == pytest.approx({"0.02": 0.0, "0.05": 1 / 3, "0.10": 1 / 3})
    assert a["collided_spawned_near"] == 1  # episode 2 starts 4 cm away
    assert a["collision_rate_spawned_far"] == 0.5  # episodes 0 and 1: one of them collides


def test_spawn_contacts_summarises_hand_built_episodes():
    from benchmarks.spawn_contacts import summarise

    collided = np.zeros((4, 4))  # (steps + 1, E): reset, then 3 steps
    collided[1:, 0] = 1.0  # in contact from step 1
    collided[3:, 1] = 1.0  # reaches the obstacle at step 3
    block = np.zeros((4, 4, 3))
    block[2:, 0, 1] = 0.05  # pushed 5 cm at step 2
    block[3, 2, 2] = 0.005  # settles 5 mm: not a push
    s = summarise(collided, np.array([-0.01, 0.015, 0.2, 0.0]), block)
    assert s["episodes"] == 4
    assert s["collided_after_step"] == [0.25, 0.25, 0.5]
    assert s["spawn_r_o_at_most_0"] == 0.5 and s["spawn_r_o_below_0.02"] == 0.75
    assert s["block_moved_over_1cm"] == 0.25


def test_policy_motion_summarises_hand_built_episodes():
    from benchmarks.policy_motion import summarise

    # Two episodes of T = 2 steps. Episode 0: the gripper goes to the block
    # (0.1 m away) in one step, then both move 0.05 m. Episode 1: the gripper
    # moves 0.1 m away from the block, which stays.
    grip = np.zeros((3, 2, 3))
    block = np.zeros((3, 2, 3))
    block[:, 0, 0] = [0.1, 0.1, 0.15]
    grip[:, 0, 0] = [0.0, 0.1, 0.15]
    block[:, 1, 0] = 0.1
    grip[:, 1, 0] = [0.0, -0.05, -0.1]
    actions = np.zeros((2, 2, 4))
    actions[:, :, 0] = [[1.0, -1.0], [0.5, -1.0]]
    s = summarise(actions, grip, block)
    assert s["episodes"] == 2
    assert s["mean_abs_action"] == pytest.approx([0.875, 0.0, 0.0, 0.0])
    assert s["gripper_path_m"] == pytest.approx((0.15 + 0.1) / 2)
    assert s["grip_block_start_m"] == pytest.approx(0.1)
    assert s["grip_block_closest_m"] == pytest.approx((0.0 + 0.1) / 2)
    assert s["grip_block_end_m"] == pytest.approx((0.0 + 0.2) / 2)
    assert s["reached_block"] == 0.5
    assert s["block_moved_m"] == pytest.approx((0.05 + 0.0) / 2)
    assert s["block_fell"] == 0.0
    assert "at_target_end" not in s

    # Targets: episode 0's block is 0.02 m from its target after step 1 and
    # 0.03 m after step 2; episode 1's block sits on its target all along.
    goal = np.array([[0.12, 0.0, 0.0], [0.1, 0.0, 0.0]])
    t = summarise(actions, grip, block, goal, threshold=0.05)
    assert {k: t[k] for k in s} == s
    assert t["block_target_end_m"] == pytest.approx((0.03 + 0.0) / 2)
    assert (t["at_target_end"], t["at_target_ever"], t["left_target"]) == (1.0, 1.0, 0.0)
    assert t["first_step_at_target_median"] == 1.0
    assert (t["targets_in_air"], t["at_target_end_in_air"], t["at_target_end_on_table"]) == (
        0.0, None, 1.0
    )  # fmt: skip
    lifted = summarise(actions, grip, block, goal + [0.0, 0.0, 0.02], threshold=0.025)
    assert (lifted["targets_in_air"], lifted["at_target_end_in_air"]) == (1.0, 0.5)
    t = summarise(actions, grip, block, goal, threshold=0.025)  # episode 0 leaves at step 2
    assert (t["at_target_end"], t["at_target_ever"], t["left_target"]) == (0.5, 1.0, 0.5)
    far = summarise(actions, grip, block, goal + 1.0)
    assert far["at_target_ever"] == 0.0 and far["first_step_at_target_median"] is None
    # Episode 1's block knocked off the table (0.3 m down); episode 0's target in the air.
    fallen = block.copy()
    fallen[2, 1, 2] = -0.3
    air = goal.copy()
    air[0, 2] = 0.1
    f = summarise(actions, grip, fallen, air)
    assert f["block_fell"] == 0.5
    assert (f["block_fell_in_air"], f["block_fell_on_table"]) == (0.0, 1.0)
    assert summarise(actions, grip, fallen + [0.0, 0.0, 0.049])["block_fell"] == 0.5  # a shift
    assert f["block_target_xy_start_in_air_m"] == pytest.approx(0.02)  # episode 0: 0.1 to 0.12
    assert f["block_target_xy_end_in_air_m"] == pytest.approx(0.03)
    assert "block_past_table_edge" not in f
    # A table top of x in [0, 0.12]: episode 0's block (x 0.15, not fallen) ends past its
    # edge; episode 1's fell, which is not "past the edge".
    edge = summarise(actions, grip, fallen, air, table_xy=(0.0, 0.12, -1.0, 1.0))
    assert edge["block_past_table_edge"] == 0.5
    wide = summarise(actions, grip, fallen, air, table_xy=(0.0, 0.2, -1.0, 1.0))
    assert wide["block_past_table_edge"] == 0.0


def test_policy_motion_reads_the_scenes_table_top():
    import mujoco

    from benchmarks.policy_motion import table_top_xy
    from mjx_fetch.env import XML_PATH

    model = mujoco.MjModel.from_xml_path(str(XML_PATH))
    # xml: <body name="table" pos="1.3 0.75 0.2"> with a box of half-sizes 0.25 0.35 0.2
    assert table_top_xy(model) == pytest.approx((1.05, 1.55, 0.4, 1.1))


@pytest.mark.parametrize(
    "flags, message",
    [
        (["--run", "missing", "--episodes", "0"], "must be positive"),
        (["--run", "missing"], "no such run directory"),
    ],
)
def test_policy_motion_rejects_bad_input_in_one_line(tmp_path, capsys, flags, message):
    from benchmarks import policy_motion

    flags = [str(tmp_path / f) if f == "missing" else f for f in flags]
    assert_one_line_usage_error(policy_motion.main, flags, capsys, message)


def test_compile_cost_times_each_stage_of_both_programs():
    from benchmarks.compile_cost import STAGES, measure, stage_times
    from ddpg_jax.config import DDPGConfig
    from ddpg_jax.point_env import PointReach

    times, compiled = stage_times(jax.jit(lambda x: 2 * x + 1), np.arange(3.0))
    np.testing.assert_array_equal(compiled(np.arange(3.0)), [1.0, 3.0, 5.0])
    assert set(times) == set(STAGES) and min(times.values()) >= 0

    config = DDPGConfig(
        hidden_sizes=(8,), batch_size=8, n_batches=2, n_cycles=1, num_envs=4, buffer_size=4 * 20
    )
    result = measure(PointReach(episode_length=5), config)
    for program in ("train_epoch", "evaluate"):
        # Each stage does work: even the tiny env's programs take measurable time.
        assert all(result[program][k] > 0 for k in STAGES), result[program]


def test_critic_fit_compares_q_with_bootstrapped_returns():
    from benchmarks.critic_fit import summarise

    # One episode of T = 2 steps, γ = 0.5: rewards -1, -1, and Q(s_2) = -2, so
    # G_1 = -1 + 0.5 * -2 = -2 and G_0 = -1 + 0.5 * -2 = -2. The critic says
    # -2 and -3: errors 0 and 1.
    q = np.array([[-2.0], [-3.0], [-2.0]])
    rewards = np.array([[-1.0], [-1.0]])
    spread = np.array([[0.5], [0.1], [9.0]])  # step T's spread is not counted
    s = summarise(q, rewards, spread, gamma=0.5)
    assert s["steps"] == 2
    assert (s["q_mean"], s["return_mean"], s["return_std_over_states"]) == (-2.5, -2.0, 0.0)
    assert s["critic_rmse"] == pytest.approx(np.sqrt(0.5))
    assert s["action_spread"] == pytest.approx(0.3)
    assert s["action_spread_over_rmse"] == pytest.approx(0.3 / np.sqrt(0.5))
    exact = summarise(np.array([[-2.0], [-2.0], [-2.0]]), rewards, spread, gamma=0.5)
    assert exact["critic_rmse"] == 0.0 and exact["action_spread_over_rmse"] == float("inf")


@pytest.mark.parametrize(
    "flags, message",
    [
        (["--run", "missing", "--actions", "1"], "--actions must be at least 2"),
        (["--run", "missing", "--episodes", "0"], "must be positive"),
        (["--run", "missing"], "no such run directory"),
    ],
)
def test_critic_fit_rejects_bad_input_in_one_line(tmp_path, capsys, flags, message):
    from benchmarks import critic_fit

    flags = [str(tmp_path / f) if f == "missing" else f for f in flags]
    assert_one_line_usage_error(critic_fit.main, flags, capsys, message)


def test_dense_toy_trains_both_rewards_and_tabulates_them(tmp_path, capsys):
    from benchmarks import dense_toy

    out = tmp_path / "toy.json"
    flags = ["--seeds", "0", "1", "--epochs", "2", "--eval-every", "1", "--num-envs", "4"]
    assert dense_toy.main([*flags, "--n-batches", "2", "--out", str(out)]) == 0
    runs = json.loads(out.read_text())["runs"]
    assert [(r["reward"], r["seed"], r["epochs"]) for r in runs] == [
        ("sparse", 0, [1, 2]),
        ("sparse", 1, [1, 2]),
        ("dense", 0, [1, 2]),
        ("dense", 1, [1, 2]),
    ]
    assert all(0.0 <= s <= 1.0 for r in runs for s in r["success"])
    assert "| dense | mean |" in capsys.readouterr().out
    table = dense_toy.table(
        [
            {"reward": "dense", "seed": s, "epochs": [10], "success": [v]}
            for s, v in [(0, 0.2), (1, 0.4)]
        ]
    )
    assert table.splitlines()[-1] == "| dense | mean | 30.0 |"
    assert_one_line_usage_error(dense_toy.main, ["--gamma", "1.5"], capsys, "gamma")
    assert_one_line_usage_error(dense_toy.main, ["--seeds", "1", "1"], capsys, "distinct")
    assert_one_line_usage_error(dense_toy.main, ["--grip", "1"], capsys, "--grip")
    assert_one_line_usage_error(dense_toy.main, ["--num-envs", "4096"], capsys, "buffer")
    # With Fetch-like fingers: a third action and a seventh observation, trained alike.
    grip_flags = ["--seeds", "0", "--reward", "dense", "--fingers", "24", "--n-batches", "2"]
    assert dense_toy.main([*flags[3:], *grip_flags, "--out", str(out)]) == 0
    saved = json.loads(out.read_text())
    assert saved["settings"]["fingers"] == 24 and len(saved["runs"]) == 1
    assert_one_line_usage_error(
        dense_toy.main, ["--grip", "0.5", "--fingers", "24"], capsys, "give one"
    )


def test_env_throughput_times_the_named_physics_and_records_it(monkeypatch, capsys):
    """--variant passes a named physics to the env, and a row says which it timed."""
    from benchmarks import env_throughput

    seen = []

    def measure(scenario, n, steps, repeats, xml_path=None, **physics):
        seen.append(physics)
        return {"backend": "mjx", "scenario": scenario, "num_envs": n, "env_steps_per_s": 1.0,
                "compile_s": 0.0}  # fmt: skip

    monkeypatch.setattr(env_throughput, "measure_mjx", measure)
    base = ["--envs", "4", "--scenarios", "s1", "--reference-seconds", "0"]
    env_throughput.main([*base, "--variant", "dt0.008x5,contacts12"])
    env_throughput.main(base)
    assert seen[0]["timestep"] == 0.008 and seen[0]["max_contact_points"] == 12
    assert seen[1] == {}
    assert "| mjx | s1 | 4 |" in capsys.readouterr().out

    # A row names its physics (the rollout and its timing stubbed: no compile).
    monkeypatch.undo()
    monkeypatch.setattr(env_throughput, "make_random_rollout", lambda env, n, steps: None)
    monkeypatch.setattr(env_throughput, "best_time", lambda fn, repeats: (3.0, 0.5))
    row = env_throughput.measure_mjx("s1", 4, 5, 1, timestep=0.008)
    assert row["physics"]["timestep"] == 0.008 and row["physics"]["max_contact_points"] == 12
    assert row["substeps"] == 5 and row["env_steps_per_s"] == 4 * 5 / 0.5
