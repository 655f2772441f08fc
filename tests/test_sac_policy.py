"""The Soft Actor-Critic behaviour policy (issue #28): ``BodyEnv`` against Gymnasium's
Humanoid-v5, a tiny resumable SAC run and its export, the ``MLPPolicy`` file's checks, and
``collect_paths`` with an MLP policy."""

import hashlib
import json

import mujoco
import numpy as np
import pytest

from iida_lite.checks import ArgumentError, UnknownNameError
from iida_lite.data import policies as pol
from iida_lite.data.policies import MLP_ARRAYS, LinearPolicy, MLPPolicy, collect_paths
from iida_lite.envs.bodies import get_body
from iida_lite.envs.body_env import BodyEnv

V5_KWARGS = {"include_cinert_in_observation": False, "include_cvel_in_observation": False,
             "include_qfrc_actuator_in_observation": False,
             "include_cfrc_ext_in_observation": False}


def gymnasium_humanoid_on_our_model():
    """Gymnasium's own ``HumanoidEnv`` (v5 code: observation, reward, termination) stepping our
    family's nominal ``MjModel`` object instead of the one it compiled from its XML."""
    import gymnasium

    env = gymnasium.make("Humanoid-v5", **V5_KWARGS).unwrapped
    stock = env.model
    env.model = get_body("humanoid").nominal_model
    env.data = mujoco.MjData(env.model)
    return env, stock


def test_body_env_is_gymnasium_humanoid_v5_on_the_nominal_model():
    """Step for step, ``BodyEnv("humanoid")`` equals Gymnasium's ``HumanoidEnv`` (v5, without
    the cinert/cvel/qfrc_actuator/cfrc_ext blocks) run on the same ``MjModel``: the same states
    bit for bit, observations (ours are float32 of the same numbers), rewards to 1e-9 relative
    (forward velocity of the centre of mass, control cost, contact cost from ``cfrc_ext``,
    healthy bonus) and the same termination step.

    What is compared is the environment code, not the model file: our nominal model is not
    Gymnasium's XML -- ``HumanoidFamily._prepare`` switches PGS to the Newton solver and adds
    contact excludes between the legs and between the forearms, and every family disables the
    solver warm start -- so stock ``Humanoid-v5`` drifts away from it (about 2e-5 in the state
    after 20 steps), and a round trip through XML (``MjSpec.to_xml``) does not give the same
    model either (it rounds body inertias and masses at ~1e-5). Gymnasium's env is therefore
    handed our compiled model object. Reset: the same uniform noise stream as Gymnasium's
    ``reset_model`` (same seed, same draws), with the root quaternion renormalised."""
    g, stock = gymnasium_humanoid_on_our_model()
    ours = get_body("humanoid").nominal_model
    assert stock.opt.solver == mujoco.mjtSolver.mjSOL_PGS  # why the stock env is not used
    assert ours.opt.solver == mujoco.mjtSolver.mjSOL_NEWTON
    assert ours.nexclude > stock.nexclude
    assert ours.opt.disableflags & mujoco.mjtDisableBit.mjDSBL_WARMSTART
    env = BodyEnv("humanoid")
    rng = np.random.default_rng(0)
    steps = 0
    for episode in range(3):
        env.reset(seed=episode)
        g.reset(seed=episode)
        q, v = g.data.qpos.copy(), g.data.qvel.copy()
        q[3:7] /= np.linalg.norm(q[3:7])
        np.testing.assert_allclose(env.state(), np.concatenate([q, v]), rtol=0, atol=1e-12)
        g.set_state(env.data.qpos.copy(), env.data.qvel.copy())
        for a in 0.15 * rng.uniform(-1.0, 1.0, (1000, 17)):
            o1, r1, term1, trunc1, info1 = env.step(a)
            o2, r2, term2, trunc2, info2 = g.step(a)
            steps += 1
            np.testing.assert_array_equal(env.state(), np.concatenate([g.data.qpos,
                                                                        g.data.qvel]))
            assert o1.dtype == np.float32 and o1.shape == o2.shape == (45,)
            np.testing.assert_array_equal(o1, o2.astype(np.float32))
            assert r1 == pytest.approx(r2, rel=1e-9, abs=1e-12)
            assert info1["x_velocity"] == pytest.approx(info2["x_velocity"], rel=1e-9, abs=1e-12)
            assert info1["contact_cost"] == pytest.approx(-info2["reward_contact"], rel=1e-9,
                                                          abs=1e-15)
            assert (term1, trunc1) == (term2, trunc2)
            if term1:
                break
        assert term1, "the random actions are meant to make the Humanoid fall"
    assert steps > 30


# ===================================================================== a tiny SAC run
def tiny(**kw):
    from iida_lite.data.sac import SACConfig

    base = {"total_steps": 200, "learning_starts": 100, "chunk_steps": 100,
            "buffer_size": 2000, "eval_episodes": 1}
    return SACConfig(**{**base, **kw})


@pytest.fixture(scope="module")
def sac_run(tmp_path_factory):
    """A 200-step SAC run resumed to 300 steps (torch's thread count restored afterwards)."""
    pytest.importorskip("stable_baselines3")
    import torch

    from iida_lite.data.sac import train_sac

    threads = torch.get_num_threads()
    folder = tmp_path_factory.mktemp("sac") / "humanoid-seed0"
    try:
        first = train_sac(tiny(), folder, verbose=False)
        first_curve = [dict(r) for r in first["curve"]]
        second = train_sac(tiny(total_steps=300), folder, verbose=False)
    finally:
        torch.set_num_threads(threads)
    return {"folder": folder, "first": first, "first_curve": first_curve, "second": second}


def test_a_tiny_sac_run_trains_and_resumes(sac_run):
    first, second, folder = sac_run["first"], sac_run["second"], sac_run["folder"]
    assert first["steps"] == 200 and [r["steps"] for r in sac_run["first_curve"]] == [100, 200]
    assert second["steps"] == 300
    assert [r["steps"] for r in second["curve"]] == [100, 200, 300]
    assert second["curve"][:2] == sac_run["first_curve"]  # resuming keeps the earlier rows
    assert [r["resumes"] for r in second["curve"]] == [0, 0, 1]
    meta = json.loads((folder / "run.json").read_text())
    assert meta["resumes"] == 1 and meta["identity"] == tiny().identity()
    for name in ("agent.zip", "replay.pkl", "curve.json", "best-actor.npz", "run.json"):
        assert (folder / name).is_file(), name
    row = second["curve"][-1]
    assert {"return", "length", "forward_velocity", "forward_velocity_min"} <= set(row)


def test_a_run_folder_refuses_other_settings(sac_run):
    from iida_lite.data.sac import train_sac

    with pytest.raises(ArgumentError, match="another --work-dir"):
        train_sac(tiny(seed=1, total_steps=400), sac_run["folder"], verbose=False)
    with pytest.raises(ArgumentError):
        train_sac(tiny(learning_starts=50, total_steps=400), sac_run["folder"], verbose=False)


@pytest.fixture(scope="module")
def exported(sac_run, tmp_path_factory):
    out = tmp_path_factory.mktemp("export") / "humanoid-sac.npz"
    path = pol.export_sac_policy(tiny(total_steps=300), sac_run["second"], out,
                                 "python -m iida_lite policy --algo sac --steps 300")
    return path


def test_export_writes_npz_and_manifest_that_load_back(exported, sac_run):
    assert exported.suffix == ".json" and exported.with_suffix(".npz").is_file()
    blob = json.loads(exported.read_text())
    assert blob["kind"] == "mlp-sac" and blob["body"] == "humanoid"
    info = blob["info"]
    assert info["algorithm"] == "SAC" and info["library"] == "stable-baselines3"
    assert info["library_version"] == __import__("stable_baselines3").__version__
    assert info["command"] == "python -m iida_lite policy --algo sac --steps 300"
    assert info["curve"] == sac_run["second"]["curve"]
    assert info["best"] == sac_run["second"]["best"]
    assert info["hyperparameters"]["net_arch"] == [256, 256]
    assert info["eval_coverage"]["n_paths"] == 10 and info["eval_coverage"]["seed"] == 12345
    fwd = info["forward_velocity"]
    assert fwd["with_collection_noise"] == info["eval_coverage"]["forward_velocity_mean"]
    assert fwd["deterministic"] == info["evaluation"]["forward_velocity"]
    assert blob["weights"]["sha256"] == pol.sha256_file(exported.with_suffix(".npz"))
    policy = MLPPolicy.load(exported)
    assert MLPPolicy.load(exported.with_suffix(".npz")).info == policy.info
    with np.load(sac_run["folder"] / "best-actor.npz") as z:  # exactly the best actor
        for name in MLP_ARRAYS:
            np.testing.assert_array_equal(policy.arrays[name], z[name])
    assert pol.read_policy(exported).info == policy.info
    # the same arrays and manifest from the same weights: the .npz bytes are reproducible
    again = policy.save(exported.parent / "copy.json")
    assert pol.sha256_file(again.with_suffix(".npz")) == blob["weights"]["sha256"]


def test_mlp_policy_acts_as_the_sb3_model_predicts(sac_run, tmp_path):
    from stable_baselines3 import SAC

    from iida_lite.data.sac import _actor_arrays

    model = SAC.load(sac_run["folder"] / "agent.zip", device="cpu")
    f = get_body("humanoid")
    saved = MLPPolicy("humanoid", _actor_arrays(model), f.action_low, f.action_high).save(
        tmp_path / "last.npz")
    policy = MLPPolicy.load(saved)
    rng = np.random.default_rng(0)
    states = f.initial_states(64, rng)
    obs = np.concatenate([f.observation(states), rng.normal(0.0, 2.0, (64, 45))])
    want, _ = model.predict(obs.astype(np.float32), deterministic=True)
    got = policy.act(obs)
    assert got.shape == (128, 17)
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-5)
    assert np.all(got >= f.action_low) and np.all(got <= f.action_high)
    np.testing.assert_array_equal(policy.actions(f, states), policy.act(obs[:64]))


# ===================================================================== the file's checks
def random_mlp(body="humanoid", hidden=16, seed=0):
    f = get_body(body)
    do = f.observation(np.zeros(f.state_dim)).shape[-1]
    rng = np.random.default_rng(seed)
    sizes = [do, hidden, hidden, f.action_dim]
    arrays = {}
    for i in range(3):
        arrays[f"W{i + 1}"] = rng.normal(0, 1 / np.sqrt(sizes[i]), (sizes[i + 1], sizes[i]))
        arrays[f"b{i + 1}"] = rng.normal(0, 0.1, sizes[i + 1])
    return MLPPolicy(body, arrays, f.action_low, f.action_high, {"made": "test"})


def test_a_tampered_npz_is_refused(tmp_path):
    path = random_mlp().save(tmp_path / "p.json")
    assert MLPPolicy.load(path).info == {"made": "test"}
    npz = path.with_suffix(".npz")
    raw = bytearray(npz.read_bytes())
    raw[-200] ^= 0x01
    npz.write_bytes(bytes(raw))
    with pytest.raises(ValueError, match="sha256"):
        MLPPolicy.load(path)


def test_shapes_that_do_not_match_the_manifest_are_refused(tmp_path):
    path = random_mlp().save(tmp_path / "p.json")
    blob = json.loads(path.read_text())
    blob["weights"]["shapes"]["W1"] = [8, 45]
    path.write_text(json.dumps(blob))
    with pytest.raises(ValueError, match="shapes"):
        MLPPolicy.load(path)
    with pytest.raises(ValueError, match="chain"):
        arrays = dict(random_mlp().arrays, W2=np.zeros((16, 15)))
        MLPPolicy("humanoid", arrays, -np.ones(17), np.ones(17))
    with pytest.raises(ValueError, match="not an MLP policy"):
        MLPPolicy.load(pol.policy_path("hopper"))


def test_policy_variants_are_found_by_name():
    assert pol.policy_path("humanoid").name == "humanoid.json"
    assert pol.policy_path("humanoid", "sac").name == "humanoid-sac.json"
    assert isinstance(pol.load_policy("humanoid"), LinearPolicy)  # the shipped datasets' one
    with pytest.raises(UnknownNameError, match="allowed.*linear.*sac"):
        pol.policy_path("humanoid", "ppo")
    sac = pol.policy_path("humanoid", "sac")
    if sac.exists():
        assert isinstance(pol.load_policy("humanoid", "sac"), MLPPolicy)
    else:
        with pytest.raises(FileNotFoundError, match="--algo sac"):
            pol.load_policy("humanoid", "sac")


# ===================================================================== collect_paths
@pytest.mark.parametrize("body", ["humanoid", "hopper"])
def test_collect_paths_with_an_mlp_policy(body):
    f = get_body(body)
    policy = random_mlp(body)
    paths = collect_paths(f, policy, 3, seed=4, max_steps=25, nthread=1)
    n = int(paths.lengths.sum())
    assert paths.n_paths == 3 and paths.lengths.shape == (3,) and n > 0
    assert paths.states.shape == paths.next_states.shape == (n, f.state_dim)
    assert paths.actions.shape == (n, f.action_dim) and paths.path_index.shape == (n,)
    assert paths.terminated.shape == paths.returns.shape == (3,)
    assert np.all(np.diff(paths.path_index) >= 0)
    np.testing.assert_array_equal(np.bincount(paths.path_index, minlength=3), paths.lengths)
    assert np.all(paths.actions >= f.action_low) and np.all(paths.actions <= f.action_high)
    again = collect_paths(f, policy, 3, seed=4, max_steps=25, nthread=2)
    for name in ("states", "actions", "next_states", "path_index", "lengths", "terminated",
                 "returns"):
        np.testing.assert_array_equal(getattr(paths, name), getattr(again, name))
    other = collect_paths(f, policy, 3, seed=5, max_steps=25, nthread=1)
    assert not np.array_equal(other.states[:1], paths.states[:1])
    # without noise, the recorded actions are the policy's (one batched call per step)
    quiet = collect_paths(f, policy, 3, seed=4, max_steps=25, action_noise=0.0, nthread=1)
    np.testing.assert_allclose(quiet.actions, policy.actions(f, quiet.states), rtol=0,
                               atol=1e-12)
    with pytest.raises(ValueError, match="policy of"):
        collect_paths(get_body("swimmer"), policy, 1, seed=0, max_steps=5)


def test_the_policy_command_hands_sac_to_its_trainer(monkeypatch):
    from iida_lite.__main__ import main
    from iida_lite.data import policy_training, sac

    seen = []
    monkeypatch.setattr(sac, "main", lambda argv=None: seen.append(argv) or 0)
    argv = ["--body", "humanoid", "--algo", "sac", "--steps", "100", "--work-dir", "w",
            "--export", "p.npz"]
    assert main(["policy", *argv]) == 0
    assert seen == [argv]
    assert policy_training.algorithm(["--body", "hopper"]) == "ars"
    assert policy_training.algorithm(argv) == "sac"
    args = policy_training.build_parser("sac").parse_args(argv)
    assert (args.steps, str(args.export)) == (100, "p.npz")
    args = policy_training.build_parser().parse_args(["--body", "hopper", "--algo", "ars"])
    assert args.algo == "ars" and args.iterations is None


def test_the_policy_command_trains_resumes_and_exports(sac_run, tmp_path, capsys):
    """End to end through ``python -m iida_lite policy --algo sac``: a copy of the 300-step run
    folder is resumed (nothing left to train) and its best actor exported with the command
    line."""
    import shutil

    import torch

    from iida_lite.__main__ import main

    folder = shutil.copytree(sac_run["folder"], tmp_path / "run")
    argv = ["policy", "--body", "humanoid", "--algo", "sac", "--steps", "300",
            "--learning-starts", "100", "--chunk-steps", "100", "--buffer-size", "2000",
            "--eval-episodes", "1", "--work-dir", str(folder),
            "--export", str(tmp_path / "humanoid-sac.npz")]
    threads = torch.get_num_threads()
    try:
        assert main(argv) == 0
    finally:
        torch.set_num_threads(threads)
    assert "exported" in capsys.readouterr().out
    policy = MLPPolicy.load(tmp_path / "humanoid-sac.json")
    assert policy.info["command"] == "python -m iida_lite " + " ".join(argv)
    assert policy.info["curve"] == sac_run["second"]["curve"]
    assert policy.info["run"]["resumes"] == 2  # the copy was resumed once more


def test_the_humanoid_data_can_come_from_the_shipped_sac_actor():
    """``MultiStepConfig.policy="sac"`` rolls the paths out with the shipped SAC actor: other
    actions from the same seeds, a cache key and recipe of their own (the actor file's hash),
    while the default keeps the standing policy and the keys of the data made before the field
    existed. An unknown policy is refused before any work."""
    import dataclasses

    from iida_lite.data.multi_step import MultiStepConfig, split_paths

    base = MultiStepConfig.smoke("humanoid", 0)
    sac = base.with_policy("sac")
    assert "policy" not in base.identity() and sac.identity()["policy"] == "sac"
    assert dataclasses.replace(base, policy="linear").key("train") == base.key("train")
    assert sac.key("train") != base.key("train")
    sha = hashlib.sha256(pol.policy_path("humanoid", "sac").read_bytes()).hexdigest()
    assert sac.recipe("train")["policy_sha256"] == sha != base.recipe("train")["policy_sha256"]
    linear_paths, sac_paths = split_paths(base, "val"), split_paths(sac, "val")
    assert linear_paths.states.shape[1] == sac_paths.states.shape[1]
    np.testing.assert_array_equal(linear_paths.states[0], sac_paths.states[0])  # same start
    assert not np.allclose(linear_paths.actions[:20], sac_paths.actions[:20])
    again = split_paths(sac, "val")
    np.testing.assert_array_equal(again.actions, sac_paths.actions)  # same seed, same paths
    with pytest.raises(ValueError, match="unknown policy 'ppo'; allowed"):
        base.with_policy("ppo")


def test_a_table1_run_on_sac_data_is_a_block_of_its_own():
    """``table1 --policy sac``: the configuration carries the policy to the data, the rows form
    their own block (variant ``sac-policy``) with a file of their own, the shipped files (no
    ``policy`` field) keep their blocks and settings, and a single-step task refuses it."""
    from iida_lite.__main__ import build_parser, table1_config
    from iida_lite.experiments.results import block_key, same_settings
    from iida_lite.experiments.scales import ExperimentConfig

    args = build_parser().parse_args(["table1", "--task", "humanoid", "--scale", "cpu",
                                      "--methods", "dr", "--policy", "sac"])
    cfg = table1_config(args)
    assert cfg.policy == "sac" and cfg.to_json()["policy"] == "sac"
    standing = ExperimentConfig(task="humanoid", scale="cpu", methods=("dr",))
    old = {k: v for k, v in standing.to_json().items() if k != "policy"}  # a shipped file
    assert same_settings(old, standing.to_json())
    assert not same_settings(old, cfg.to_json())
    assert block_key({"config": cfg.to_json(), "runs": []})[-1] == "sac-policy"
    assert block_key({"config": old, "runs": []}) == block_key(
        {"config": standing.to_json(), "runs": []})
    assert block_key({"config": {**cfg.to_json(), "variant": "seeds10"}, "runs": []})[-1] == (
        "seeds10-sac-policy")
    with pytest.raises(ValueError, match="policy='sac' applies to the multi-step bodies"):
        ExperimentConfig(task="slide_puck", scale="cpu", policy="sac")
    with pytest.raises(ValueError, match="policy"):
        ExperimentConfig(task="humanoid", scale="cpu", policy="ppo")


def test_floors_and_open_loop_curves_follow_the_policy_of_the_data(tmp_path, monkeypatch):
    """``floors --policy sac`` measures the floors of the SAC actor's data (other numbers than
    the standing policy's, ``policy`` in the config, a ``-sac-policy`` file of its own), the
    standing policy's config stays as the shipped files have it, a body without a SAC actor is
    refused before any file is written, and ``openloop --policy sac`` hands the policy to its
    study and names its file after it."""
    from iida_lite import __main__ as cli
    from iida_lite.experiments.floors_study import run_floors_study

    standing = run_floors_study(("humanoid",), "smoke", (0,), progress=False)
    sac = run_floors_study(("humanoid",), "smoke", (0,), progress=False, policy="sac")
    assert "policy" not in standing["config"] and sac["config"]["policy"] == "sac"
    a, b = standing["floors"]["humanoid"]["0"], sac["floors"]["humanoid"]["0"]
    assert a["spread"] != b["spread"] and a["train_mean"] != b["train_mean"]
    out = tmp_path / "floors.json"
    with pytest.raises(FileNotFoundError, match=r"no 'sac' behaviour policy for \['hopper'\]"):
        run_floors_study(("humanoid", "hopper"), "smoke", (0,), path=out, policy="sac")
    assert not out.exists()

    seen = {}
    monkeypatch.setattr("iida_lite.paths.results_dir", lambda: tmp_path)
    monkeypatch.setattr("iida_lite.experiments.floors_study.run_floors_study",
                        lambda *a, **k: seen.update(floors=k))
    monkeypatch.setattr("iida_lite.experiments.open_loop_study.run_open_loop_study",
                        lambda **k: seen.update(openloop=k) or {"curves": {}})
    monkeypatch.setattr("iida_lite.analysis.open_loop.plot_open_loop", lambda ax, res: None)
    assert cli.main(["floors", "--bodies", "humanoid", "--scale", "smoke", "--policy",
                     "sac"]) == 0
    assert seen["floors"]["policy"] == "sac"
    assert seen["floors"]["path"] == tmp_path / "floors-smoke-sac-policy.json"
    assert cli.main(["openloop", "--task", "humanoid", "--scale", "smoke", "--policy",
                     "sac"]) == 0
    assert seen["openloop"]["policy"] == "sac"
    assert seen["openloop"]["path"] == tmp_path / "openloop-humanoid-smoke-sac-policy.json"


def test_the_sac_policy_rows_were_made_with_the_shipped_actor():
    """Every shipped Table I file on SAC-policy data names the behaviour-policy manifest its
    paths came from, per seed, and it is the shipped one: a re-exported actor without rebuilt
    rows fails here (then rebuild the rows, and with them the floors, open-loop curves and
    ceiling entries of ``--policy sac``, which carry no hash of their own). A run records the
    manifest's hash itself (``table1.dataset_facts``); the two shipped files predate that and
    carry the hash read from their cached datasets' recipes (their note says so)."""
    from iida_lite.experiments.results import load_results, shipped_files
    from iida_lite.experiments.table1 import dataset_facts

    files = [p for p in shipped_files("table1-*.json")
             if load_results(p)["config"].get("policy", "linear") != "linear"]
    assert files, "no SAC-policy rows shipped"
    for path in files:
        res = load_results(path)
        body = res["config"]["task"]
        sha = hashlib.sha256(pol.policy_path(body, res["config"]["policy"]).read_bytes())
        for seed in res["config"]["seeds"]:
            recorded = res.get("data", {}).get(str(seed), {}).get("policy_sha256")
            assert recorded == sha.hexdigest(), (
                f"{path.name} seed {seed} was made with policy manifest {recorded}, but "
                f"data/policies/{body}-sac.json is {sha.hexdigest()}: rebuild its rows or "
                "restore the actor")

    class Split:
        recipe = {"policy_sha256": "abc"}

        @staticmethod
        def status_counts():
            return None

    assert dataset_facts({"train": Split, "test": Split}, "sac") == {"policy_sha256": "abc"}
    assert dataset_facts({"train": Split, "test": Split}) == {}
