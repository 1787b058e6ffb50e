"""Conformance tests of mecbench/UavMec-v0, modelled on MO-Gymnasium's tests/test_envs.py:
Gymnasium's check_env, determinism, reward bounds, pickling, the MO wrappers and vector envs,
and the cross-check with the Rust simulator (the replay binary) bit for bit."""

from __future__ import annotations

import json
import pickle
import struct
import warnings

import gymnasium as gym
import mo_gymnasium as mo_gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env, data_equivalence
from mo_gymnasium.wrappers import LinearReward, MORecordEpisodeStatistics
from mo_gymnasium.wrappers.vector import MOSyncVectorEnv

import mecbench
from conftest import run_replay

ENV_ID = "mecbench/UavMec-v0"

# Small cells (short episodes, so that rollouts cross episode ends), and the presets.
CONFIGS = {
    "paper": dict(gds=5, slots=30),
    "learnable-sa": dict(preset="learnable", gds=6, slots=40, scheduler="sa"),
    "busy-clip-sjf": dict(
        gds=4, slots=25, area_m=[150.0, 150.0], arrival_prob=0.9, boundary="clip", scheduler="sjf"
    ),
    "drain-priority": dict(gds=3, slots=20, drain=True, scheduler={"kind": "priority"}),
    "single-nearest": dict(gds=5, slots=30, alpha="single-nearest", observe_gd_positions=True),
}


def make(name: str):
    return mo_gym.make(ENV_ID, **CONFIGS[name])


def rollout(env, seed: int, steps: int, action_seed: int = 0):
    """`steps` slots of random actions from reset(seed); resets (unseeded) at each episode end.
    Returns every transition."""
    rng = np.random.default_rng(action_seed)
    out = [env.reset(seed=seed)]
    for _ in range(steps):
        a = rng.uniform(-1, 1, 3).astype(np.float32)
        t = env.step(a)
        out.append(t)
        if t[2] or t[3]:
            out.append(env.reset())
    return out


@pytest.mark.parametrize("name", CONFIGS)
def test_check_env(name):
    # As MO-Gymnasium's test_all_env_api: LinearReward makes the reward the scalar check_env
    # expects (mo_gymnasium.make turns the passive checker's reward check off).
    check_env(LinearReward(make(name)), skip_render_check=True)
    # The raw environment passes too; the only complaints are about the vector reward.
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(make(name).unwrapped, skip_render_check=True)
    assert all("reward" in str(w.message) for w in caught), [str(w.message) for w in caught]


@pytest.mark.parametrize("name", CONFIGS)
def test_two_rollouts_from_the_same_seed_are_identical(name):
    a = rollout(make(name), seed=11, steps=70)
    b = rollout(make(name), seed=11, steps=70)
    assert len(a) == len(b)
    for x, y in zip(a, b):
        assert data_equivalence(x, y, exact=True)
    # Another seed is another cell (map and arrivals).
    c = rollout(make(name), seed=12, steps=70)
    assert not data_equivalence(a[0][0], c[0][0])


@pytest.mark.parametrize("name", CONFIGS)
def test_every_observation_and_reward_inside_its_space(name):
    env = make(name)
    rewards = []
    for t in rollout(env, seed=3, steps=120):
        if len(t) == 5:
            obs, r = t[0], t[1]
            assert r.dtype == np.float64 and r.shape == (2,)
            assert env.unwrapped.reward_space.contains(r), r
            rewards.append(r)
        else:
            obs = t[0]
        assert env.observation_space.contains(obs)
    assert env.unwrapped.reward_dim == 2
    assert np.all(np.array(rewards) < 0)


def test_reward_bounds_hand_worked():
    # Paper constants, N = 10, T = 300, tau = 1: the most delay of a slot is N T tau = 3000
    # task-s, over D_ref 500 = 6, plus W = 10. The most energy: P(30 m/s) = 356.28 W
    # (docs/env-model.md; plugins/sdk feasible.rs), kappa f^3 = 2.7 W, N P_RX = 1 W; over
    # E_ref 200 plus W.
    env = mo_gym.make(ENV_ID)
    low = env.unwrapped.reward_space.low
    assert low[0] == -16.0
    assert abs(low[1] - (-(356.28 + 2.7 + 1.0) / 200 - 10)) < 1e-4
    assert list(env.unwrapped.reward_space.high) == [0.0, 0.0]


@pytest.mark.parametrize("name", CONFIGS)
def test_pickle_round_trip(name):
    env = make(name)
    env.reset(seed=5)
    rng = np.random.default_rng(1)
    for _ in range(7):
        env.step(rng.uniform(-1, 1, 3).astype(np.float32))
    # Mid-episode: the copy continues exactly where the original is.
    copy = pickle.loads(pickle.dumps(env))
    for _ in range(60):
        a = rng.uniform(-1, 1, 3).astype(np.float32)
        x, y = env.step(a), copy.step(a)
        assert data_equivalence(x, y, exact=True)
        if x[2]:
            assert data_equivalence(env.reset(), copy.reset(), exact=True)
    # As MO-Gymnasium's _test_pickle_env.
    p = pickle.loads(pickle.dumps(env))
    assert data_equivalence(env.reset(), p.reset(), exact=True)
    a = env.action_space.sample()
    assert data_equivalence(env.step(a), p.step(a), exact=True)


def test_episode_end_info_and_wrappers():
    env = MORecordEpisodeStatistics(mo_gym.make(ENV_ID, gds=5, slots=30), gamma=1.0)
    env.reset(seed=2)
    rng = np.random.default_rng(0)
    total = np.zeros(2)
    steps = 0
    while True:
        obs, r, term, trunc, info = env.step(rng.uniform(-1, 1, 3).astype(np.float32))
        total += r
        steps += 1
        if term or trunc:
            break
    assert steps == 30 and term and not trunc
    assert info["episode"]["l"] == 30
    np.testing.assert_allclose(info["episode"]["r"], total, rtol=1e-5)
    # f1 and f2 are the sums of the slots' delay and energy: reward = -(D / 500, E / 200) with
    # no penalty unless a slot was penalised (none is: a 1 km map, 30 slots from inside it).
    stats = env.unwrapped.simulator.stats()
    assert info["f1"] == stats["f1"] and info["f2"] == stats["f2"]
    assert info["f2"] == pytest.approx(info["flight_j"] + info["compute_j"] + info["receive_j"])
    if info["penalised_slots"] == 0:
        assert -total[0] * 500 == pytest.approx(info["f1"], rel=1e-12)
        assert -total[1] * 200 == pytest.approx(info["f2"], rel=1e-12)
    # LinearReward: the scalar w . r.
    lin = LinearReward(mo_gym.make(ENV_ID, gds=5, slots=30), weight=np.array([0.3, 0.7]))
    raw = mo_gym.make(ENV_ID, gds=5, slots=30)
    lin.reset(seed=4)
    raw.reset(seed=4)
    for _ in range(10):
        a = rng.uniform(-1, 1, 3).astype(np.float32)
        s, r = lin.step(a)[1], raw.step(a)[1]
        assert np.isscalar(s) or np.ndim(s) == 0
        assert s == pytest.approx(0.3 * r[0] + 0.7 * r[1], rel=1e-6)


def test_mo_sync_vector_env():
    n = 3
    vec = MOSyncVectorEnv([lambda: mo_gym.make(ENV_ID, gds=4, slots=10) for _ in range(n)])
    obs, _ = vec.reset(seed=20)
    # Gymnasium seeds the copies 20, 21, 22: each is that cell's first evaluation episode.
    for i in range(n):
        single, _ = mo_gym.make(ENV_ID, gds=4, slots=10).reset(seed=20 + i)
        np.testing.assert_array_equal(obs[i], single)
    for _ in range(25):
        obs, rewards, term, trunc, infos = vec.step(vec.action_space.sample())
        assert rewards.shape == (n, 2)
        assert obs.shape == (n, vec.single_observation_space.shape[0])


def options_yaml(options: dict, seed: int, stream: str, episode: int) -> str:
    env = {k: v for k, v in options.items() if k != "scheduler"}
    sched = options.get("scheduler", "fcfs")
    sched = {"kind": sched} if isinstance(sched, str) else sched
    return (
        f"env: {json.dumps(env)}\nscheduler: {json.dumps(sched)}\n"
        f"seed: {seed}\nstream: {stream}\nepisode: {episode}\n"
    )


def f32_bits(a) -> list[int]:
    return [struct.unpack("<I", struct.pack("<f", x))[0] for x in np.asarray(a, np.float32)]


@pytest.mark.parametrize("name", CONFIGS)
@pytest.mark.parametrize("seed,episode", [(1, 0), (7, 2)])
def test_f1_f2_bit_for_bit_with_the_rust_simulator(replay_bin, tmp_path, name, seed, episode):
    # The Python environment and the harness's simulator (the replay binary: the suite's env
    # parsing, the harness's map and evaluation-episode seeds) on the same seed and actions.
    options = CONFIGS[name]
    env = mo_gym.make(ENV_ID, **options)
    env.reset(seed=seed, options={"episode": episode})
    rng = np.random.default_rng(seed * 100 + episode)
    actions = []
    while True:
        a = env.action_space.sample() if rng.random() < 0.5 else rng.uniform(-1.2, 1.2, 3)
        actions.append(np.asarray(a, dtype=np.float64))
        obs, r, term, trunc, info = env.step(a)
        if term:
            break
    rust = run_replay(replay_bin, tmp_path, options_yaml(options, seed, "eval", episode), actions)
    assert rust["slots"] == len(actions) == options["slots"]
    for key, ours in [
        ("f1_task_s", info["f1"]),
        ("f2_j", info["f2"]),
        ("flight_j", info["flight_j"]),
        ("compute_j", info["compute_j"]),
        ("receive_j", info["receive_j"]),
    ]:
        assert rust[key].hex() == float(ours).hex(), key
    stats = env.unwrapped.simulator.stats()
    for key in ["generated", "uploaded", "completed", "unfinished", "penalised_slots"]:
        assert rust[key] == info[key] == stats[key], key
    assert rust["obs"] == f32_bits(obs)
    assert info["generated"] > 0


def test_native_vector_env_is_the_harness_training_stream(replay_bin, tmp_path):
    # Copies reset in turn take the training VecEnv's k = 1, 2, ...: with equal episode
    # lengths copy i runs episode k = i + 1, then k = n + i + 1.
    n, options = 4, dict(gds=5, slots=12, scheduler="sa")
    vec = mecbench.UavMecVectorEnv(n, **options)
    obs, _ = vec.reset(seed=9)
    assert obs.shape == (n, vec.single_observation_space.shape[0])
    assert vec.metadata["autoreset_mode"] == gym.vector.AutoresetMode.SAME_STEP
    rng = np.random.default_rng(3)
    history = [[] for _ in range(n)]
    finals = []
    for t in range(2 * options["slots"]):
        acts = rng.uniform(-1, 1, (n, 3))
        for i in range(n):
            history[i].append(acts[i])
        obs, rew, term, trunc, info = vec.step(acts)
        assert rew.shape == (n, 2) and not trunc.any()
        for i in range(n):
            assert vec.reward_space.contains(rew[i])
            assert vec.single_observation_space.contains(obs[i])
        if term.any():
            assert term.all() and info["_final_obs"].all()
            finals.append(info)
    assert len(finals) == 2 and vec.resets == 3 * n
    # Every copy's two episodes against the replay of the harness's training episodes.
    for e, info in enumerate(finals):
        for i in range(n):
            k = e * n + i + 1
            acts = history[i][e * options["slots"] : (e + 1) * options["slots"]]
            rust = run_replay(replay_bin, tmp_path, options_yaml(options, 9, "train", k), acts)
            assert rust["f1_task_s"].hex() == float(info["final_info"]["f1"][i]).hex()
            assert rust["f2_j"].hex() == float(info["final_info"]["f2"][i]).hex()
            assert rust["obs"] == f32_bits(info["final_obs"][i])
    # The same through Gymnasium's make_vec and the vector entry point.
    v2 = gym.make_vec(ENV_ID, num_envs=n, vectorization_mode="vector_entry_point", **options)
    o2, _ = v2.reset(seed=9)
    np.testing.assert_array_equal(o2, vec.reset(seed=9)[0])


def test_native_vector_env_buffers_without_copy():
    vec = mecbench.UavMecVectorEnv(3, copy=False, gds=4, slots=5)
    obs, _ = vec.reset(seed=1)
    o1 = vec.step(np.zeros((3, 3), np.float32))[0]
    assert o1 is obs  # the preallocated buffer
    with pytest.raises(ValueError, match=r"shape \(3, 3\)"):
        vec.step(np.zeros((2, 3)))


def test_a_bad_option_is_a_value_error_naming_it():
    cases = {
        "gds": dict(gds=0),
        "gdss": dict(gdss=3),
        "altitude_m": dict(altitude_m=2e4),
        "area_m": dict(area_m=[100.0, -1.0]),
        "observation.bits": dict(observation={"bits": "linear"}),
        "arrival_prob": dict(arrival_prob=1.5),
        "preset": dict(preset="learnabel"),
        "scheduler.kind": dict(scheduler="lifo"),
        "scheduler.colling": dict(scheduler={"kind": "sa", "colling": 0.9}),
        "kind": dict(kind="pendulum"),
        "max_elevation_off_nadir_rad": dict(max_elevation_off_nadir_rad=2.0),
    }
    for key, opts in cases.items():
        with pytest.raises(ValueError, match=f"`{key}`") as e:
            mo_gym.make(ENV_ID, **opts)
        assert "panic" not in str(e.value).lower()
    with pytest.raises(TypeError, match="`slot_s`"):
        mo_gym.make(ENV_ID, slot_s=object())


def test_options_take_effect():
    env = mo_gym.make(ENV_ID, preset="learnable", gds=7)
    # 5 + 4 N + 4 values under the learnable preset (docs/env-model.md section 4).
    assert env.observation_space.shape == (5 + 4 * 7 + 4,)
    assert "action: velocity" in env.unwrapped.config_yaml()
    assert "kind: fcfs" in env.unwrapped.config_yaml()
    sa = mo_gym.make(ENV_ID, scheduler={"kind": "sa", "cooling": 0.9})
    assert "cooling: 0.9" in sa.unwrapped.config_yaml()
    assert mo_gym.make(ENV_ID, gds=3).unwrapped.simulator.gd_positions.shape == (3, 2)


def test_step_errors():
    env = mecbench.UavMecEnv(gds=2, slots=2)
    with pytest.raises(RuntimeError, match="reset"):
        env.step(np.zeros(3, np.float32))
    env.reset(seed=0)
    with pytest.raises(ValueError, match="3 numbers"):
        env.step(np.zeros(2))
    env.step([0.0, 0.0, 0.0])
    assert env.step((0.0, 0.0, 0.0))[2]
    with pytest.raises(RuntimeError, match="reset"):
        env.step(np.zeros(3))


def test_feasible_box_and_hv_fraction_as_the_harness():
    # docs/studies/energy-floor.md, the acceptance run of benchmarks/learnable.yaml (preset learnable, SA,
    # 3 evaluation episodes): f1_box 231,231 task-s on seed 1, f2_box 107,995 J.
    box = mecbench.feasible_box(1, 3, preset="learnable", scheduler="sa")
    assert round(box[0]) == 231231 and round(box[1]) == 107995
    assert mecbench.feasible_box(1, 3, drain=True) is None
    # Hand-worked: points (1, 3), (2, 1) in the box (4, 4): 3 x 1 + 2 x 2 = 7 of 16; a
    # dominated point adds nothing.
    assert mecbench.hypervolume([(1, 3), (2, 1), (3, 3)], (4, 4)) == 7.0
    assert mecbench.hv_fraction([(1, 3), (2, 1)], (4, 4)) == 7 / 16
    # The box is the f1 of serving nothing: an idle policy's f1 on episode 0 is at most f1_box
    # of that one episode.
    env = mo_gym.make(ENV_ID, gds=4, slots=20)
    env.reset(seed=2)
    box1 = env.unwrapped.feasible_box(1)
    while True:
        *_, term, _, info = env.step(np.array([0.0, -1.0, -1.0], np.float32))  # hover, no upload
        if term:
            break
    assert info["f1"] == box1[0]
    assert info["f2"] <= box1[1]


def test_fixed_cell_runs_the_harness_training_stream(replay_bin, tmp_path):
    # cell=3, reset(seed=0): stream 0 of cell 3, the single-policy training VecEnv's episodes
    # k = 1, 2 (the replay's `stream: train`), all on cell 3's map.
    options = dict(gds=4, slots=15, scheduler="sjf")
    env = mo_gym.make(ENV_ID, cell=3, **options)
    rng = np.random.default_rng(8)
    for k, reset in [(1, lambda: env.reset(seed=0)), (2, env.reset)]:
        _, info = reset()
        assert info == {"cell_seed": 3, "stream": 0, "episode": k}
        actions = []
        while True:
            actions.append(rng.uniform(-1, 1, 3))
            *_, term, _, end = env.step(actions[-1])
            if term:
                break
        rust = run_replay(replay_bin, tmp_path, options_yaml(options, 3, "train", k), actions)
        assert rust["f1_task_s"].hex() == end["f1"].hex() and rust["f2_j"].hex() == end["f2"].hex()
    # Another stream is other episodes on the same map.
    other = mo_gym.make(ENV_ID, cell=3, **options)
    other.reset(seed=1)
    np.testing.assert_array_equal(
        other.unwrapped.simulator.gd_positions, env.unwrapped.simulator.gd_positions
    )
    assert not np.array_equal(other.unwrapped.simulator.observe(), env.reset(seed=0)[0])
    # A pickled copy mid-episode continues identically.
    env.step(np.zeros(3))
    copy = pickle.loads(pickle.dumps(env))
    a = np.full(3, 0.25)
    assert data_equivalence(env.step(a), copy.step(a), exact=True)


def test_native_vector_env_same_numbers_whatever_the_thread_count(replay_bin, tmp_path):
    # 40 copies are three jobs of 16, 16 and 8, stepped on one thread and on three; the copies
    # whose episodes end take the next episode seeds in copy order, whichever thread ran them.
    n, options = 40, dict(gds=3, slots=8, drain=True, scheduler="sjf")
    runs = []
    for threads in (1, 3):
        vec = mecbench.UavMecVectorEnv(n, threads=threads, **options)
        assert vec.threads == threads
        rng = np.random.default_rng(5)
        out = [vec.reset(seed=4)[0]]
        history = [[] for _ in range(n)]
        episodes = []  # (copy, k, actions, f1, f2) of every episode that ended
        k_of = list(range(1, n + 1))
        k_next = n + 1
        for _ in range(40):
            acts = rng.uniform(-1, 1, (n, 3))
            obs, rew, term, _, info = vec.step(acts)
            out += [obs, rew, term]
            for i in range(n):
                history[i].append(acts[i])
                if term[i]:
                    fi = info["final_info"]
                    episodes.append((i, k_of[i], history[i], fi["f1"][i], fi["f2"][i]))
                    history[i], k_of[i], k_next = [], k_next, k_next + 1
            if term.any():
                out += [info["final_obs"], info["final_info"]["f1"], info["final_info"]["f2"]]
        assert vec.resets == k_next - 1
        runs.append((out, vec.resets, episodes))
    (a, ka, ea), (b, kb, eb) = runs
    assert ka == kb > n
    assert len(a) == len(b)
    for x, y in zip(a, b):
        np.testing.assert_array_equal(x, y)
    # The episodes the copies took, in copy order, are the harness's training episodes k.
    assert len(eb) == kb - n
    for i, k, acts, f1, f2 in eb[:: max(len(eb) // 6, 1)]:
        rust = run_replay(replay_bin, tmp_path, options_yaml(options, 4, "train", k), acts)
        assert rust["f1_task_s"].hex() == float(f1).hex(), (i, k)
        assert rust["f2_j"].hex() == float(f2).hex(), (i, k)
    with pytest.raises(ValueError, match="threads"):
        mecbench.UavMecVectorEnv(2, threads=0, gds=3)

def test_native_vector_env_buffers_cannot_be_reallocated():
    # The steps write into the buffers with the GIL released: Python must not be able to move
    # them.
    vec = mecbench.UavMecVectorEnv(20, copy=False, threads=2, gds=3, slots=5)
    obs, _ = vec.reset(seed=1)
    assert not obs.flags.owndata
    with pytest.raises(ValueError):
        obs.resize((3, obs.shape[1]), refcheck=False)
    vec.step(np.zeros((20, 3)))
