"""Dataset generation, schema validation, determinism, index and stats.

Runs against a small fake env implementing the ``onis/envs/CONTRACT.md`` API; the last
test uses the real ``onis.envs`` (tiny, short episodes) when it can be imported.
"""
import hashlib
import itertools
import json
import os
import shutil
import types
from dataclasses import dataclass

import h5py
import numpy as np
import pytest

from conftest import ROOT
from onis import params
from onis.data import generate, schema
from onis.data.index import DatasetIndex, build_index
from onis.data.instructions import parse_instruction
from onis.data.schema import SchemaError, validate_file
from onis.data.stats import dataset_stats, format_stats


# ----------------------------------------------------------------------------- fake env
@dataclass(frozen=True)
class FakeDynamics:
    m: float
    b: float = 0.0
    l: float = 0.0


_DEFAULT = ("slide puck", "close drawer", "push button", "open door")
_TARGETS = {"slide puck": (-0.3, 0.6, 0.05), "close drawer": (0.3, 0.7, 0.1),
            "push button": (0.0, 0.85, 0.2), "open door": (0.25, 0.5, 0.15)}


class FakeEnv:
    """Point 'hand' that must visit one target per subtask, in order."""

    def __init__(self, subtasks, dynamics, render_size=16, camera="scene", max_steps=None,
                 seed=0, w_scale=0.5, max_steps_per_subtask=40):
        self.subtasks = tuple(subtasks)
        self.K = len(self.subtasks)
        self.dynamics = dynamics
        self.render_size = render_size
        self.max_steps = max_steps or max_steps_per_subtask * self.K
        self.w_scale = w_scale
        self.rng = np.random.default_rng(seed)

    def _obs(self):
        o = np.zeros(140)
        o[:3] = self.hand
        o[4:4 + 3 * self.K] = self.targets.reshape(-1)
        return o

    def _info(self, w_applied=0.0):
        ss = np.zeros(self.K, bool)
        ss[:self.n] = True
        return {"n_completed": self.n, "subtask_success": ss, "stage": self.n,
                "success": self.n == self.K, "w": self.w, "w_applied": w_applied}

    def reset(self, seed=None):
        if seed is not None:
            self.rng = np.random.default_rng(seed)
        self.hand = np.array([0.0, 0.6, 0.2])
        self.targets = np.array([_TARGETS[s] for s in self.subtasks]) + \
            self.rng.uniform(-0.02, 0.02, (self.K, 3))
        self.n, self.t = 0, 0
        self.w = self.dynamics.l * self.w_scale
        return self._obs(), self._info()

    def step(self, action):
        a = np.clip(np.asarray(action, float), -1, 1)
        w = self.w
        self.hand = self.hand + 0.05 * (a[:3] + w)
        self.t += 1
        self.w = self.dynamics.m * self.w_scale
        r = 0
        if self.n < self.K and np.linalg.norm(self.hand - self.targets[self.n]) < 0.03:
            self.n += 1
            r = 1
        term = self.n == self.K
        trunc = (not term) and self.t >= self.max_steps
        return self._obs(), float(r), term, trunc, self._info(w)

    def render(self):
        S = self.render_size
        img = np.full((S, S, 3), 200, np.uint8)
        x = int(np.clip((self.hand[0] + 0.5) * S, 0, S - 1))
        y = int(np.clip((self.hand[1] - 0.3) / 0.7 * S, 0, S - 1))
        img[y, x] = (255, 0, 0)
        img[:, :, 2] = (self.n * 60) % 256
        return img

    def close(self):
        pass


class FakeExpert:
    def __init__(self, env):
        self.env = env

    def act(self, obs, info):
        e = self.env
        k = min(info["n_completed"], e.K - 1)
        d = (e.targets[k] - obs[:3]) / 0.05
        a = np.zeros(4, np.float32)
        a[:3] = np.clip(d - info["w"], -1, 1)  # compensate the known w
        return a


class BadExpert(FakeExpert):
    def act(self, obs, info):  # never reaches anything
        return np.zeros(4, np.float32)


def _api(expert=FakeExpert):
    tasks = list(itertools.permutations(_DEFAULT))
    ms = tuple(np.round(np.linspace(-0.3, 0.3, 13), 2))
    return types.SimpleNamespace(
        SUBTASKS={s: None for s in _DEFAULT}, DEFAULT_SUBTASKS=_DEFAULT, TASKS=tasks,
        TRAIN_TASK_IDS=tuple(range(16)), EVAL_TASK_IDS=tuple(range(16, 24)),
        DynamicsParams=FakeDynamics, TRAIN_M_VALUES=ms,
        training_configs=lambda: [FakeDynamics(m=m, b=0.0, l=m) for m in ms],
        MultiStageMetaWorld=FakeEnv, Expert=expert, STATE_DIM=140, ACTION_DIM=4)


def _cfg(**data):
    """The sections the generators read, typed as onis.config.Config gives them (built
    directly: 16-px frames keep these tests fast, below params.yaml's smallest render size)."""
    d = {"episodes_per_task": 1, "annotated_episodes": 3, "eval_demos_per_task": 1, "val_demos_per_task": 1,
         "render_size": 16, "frame_stride": 3, "seed": 0, "expert_noise": 0.0, "expert_noise_rho": 0.0, "task_ids": [0, 5], "config_ids": [0, 1, 2]}
    d.update(data)
    return types.SimpleNamespace(
        env=params.Env(subtasks=list(_DEFAULT), max_steps_per_subtask=40, w_scale=0.5, jitter=0.02, camera="scene"),
        dynamics=types.SimpleNamespace(train_m=[-0.3, 0.0, 0.3]), data=params.Data(**d))


def _sha(p):
    return hashlib.sha256(open(p, "rb").read()).hexdigest()


@pytest.fixture(autouse=True)
def _quiet(monkeypatch):
    monkeypatch.setenv("ONIS_NO_PROGRESS", "1")


@pytest.fixture
def train_file(tmp_path):
    p = str(tmp_path / "config_1.h5")
    info = generate.generate_config_dataset(_cfg(), 1, p, _env_api_override=_api())
    return p, info


# ----------------------------------------------------------------------------- tests
def test_generated_file_validates(train_file):
    p, info = train_file
    validate_file(p, deep=True)
    assert info["episodes"] == 2 and info["kind"] == "train"
    assert info["expert_success"] == 1.0 and info["full_success"] == 1.0
    assert os.listdir(os.path.dirname(p)) == ["config_1.h5"]  # no temp files left
    with h5py.File(p, "r") as f:
        assert f.attrs["kind"] == "train" and int(f.attrs["config_id"]) == 1
        assert json.loads(f.attrs["dynamics"]) == {"m": 0.0, "b": 0.0, "l": 0.0}
        g = f["data/demo_0"]
        T = int(g.attrs["num_samples"])
        assert g["states"].shape == (T, 140) and g["actions"].dtype == np.float32
        assert list(g["frame_index"][()]) == list(range(0, T, 3))
        assert g["obs/frames"].shape[1:] == (16, 16, 3)
        assert g["obs/frames"].compression == "gzip"
        assert len(g["skill_boundaries"]) == 4
        sid = g["subtask_ids"][()]
        sb = g["skill_boundaries"][()]
        # stage increments right after each boundary
        for k, t in enumerate(sb[:-1]):
            assert sid[t] == k and sid[t + 1] == k + 1
        subs = json.loads(g.attrs["subtasks"])
        assert parse_instruction(g.attrs["instruction"]) == subs
        assert "subtask_instructions" not in g


def test_frames_roundtrip_direct_chunks(tmp_path):
    # precompressed chunks read back identical to the rendered frames
    env = FakeEnv(_DEFAULT, FakeDynamics(0.1, 0, 0.1), render_size=16)
    rec = generate.run_episode(env, FakeExpert, 3, 2)
    env2 = FakeEnv(_DEFAULT, FakeDynamics(0.1, 0, 0.1), render_size=16)
    rec2 = generate.run_episode(env2, FakeExpert, 3, 2, pool=None)
    assert rec.T == rec2.T
    p = str(tmp_path / "x.h5")
    with h5py.File(p, "w") as f:
        g = f.create_group("data")
        schema.write_episode(g, 0, task_id=0, subtasks=_DEFAULT, instruction="x", seed=3,
                             m=0.1, b=0, l=0.1, states=rec.states, actions=rec.actions,
                             subtask_ids=rec.subtask_ids,
                             skill_boundaries=rec.skill_boundaries, w=rec.w,
                             frame_index=rec.frame_index, frame_chunks=rec.frame_chunks,
                             frame_size=16, n_completed=rec.n_completed, success=rec.success)
    env3 = FakeEnv(_DEFAULT, FakeDynamics(0.1, 0, 0.1), render_size=16)
    obs, info = env3.reset(seed=3)
    first = env3.render()
    with h5py.File(p, "r") as f:
        assert np.array_equal(f["data/demo_0/obs/frames"][0], first)
    # w recorded = the w applied (m * w_scale here; l * w_scale on step 0)
    assert np.allclose(rec.w[1:], 0.05)


def test_dart_noise_moves_the_executed_action_not_the_label():
    """data.expert_noise (DART): the env executes the noisy action, the file records the clean
    expert action at the state it was taken in; seeded; 0 = the plain expert rollout."""
    executed = []

    class Recording(FakeEnv):
        def step(self, a):
            executed.append(np.array(a, np.float32))
            return super().step(a)

    def run(noise, seed=3):
        executed.clear()
        env = Recording(_DEFAULT, FakeDynamics(0.0), render_size=16)
        rec = generate.run_episode(env, FakeExpert, seed, 2, pool=None, noise=noise)
        return rec, np.stack(executed)

    clean, ex0 = run(0.0)
    np.testing.assert_array_equal(clean.actions, ex0)
    noisy, ex1 = run(0.3)
    d = ex1[:, :3] - noisy.actions[:, :3]
    assert np.abs(d).max() > 0.05 and np.all(ex1[:, 3] == noisy.actions[:, 3])   # arm only
    assert np.all(np.abs(ex1) <= 1.0)
    # the label is the (stateless) expert's action at the recorded, off-path state
    env = Recording(_DEFAULT, FakeDynamics(0.0), render_size=16)
    env.reset(seed=3)
    expert = FakeExpert(env)
    n = min(len(noisy.states), len(clean.states))
    assert not np.allclose(noisy.states[:n], clean.states[:n])
    for t in range(len(noisy.states)):
        want = expert.act(noisy.states[t], {"n_completed": int(noisy.subtask_ids[t]), "w": 0.0})
        np.testing.assert_allclose(noisy.actions[t], want, atol=1e-6)
    again, ex2 = run(0.3)                       # seeded
    np.testing.assert_array_equal(ex1, ex2)
    np.testing.assert_array_equal(noisy.actions, again.actions)
    np.testing.assert_array_equal(noisy.executed, ex1)   # the record keeps what was executed


def test_correlated_dart_noise_is_an_ar1_process():
    """data.expert_noise_rho: n_t = rho n_{t-1} + sqrt(1 - rho^2) e_t -- same std, lag-1
    autocorrelation rho; rho = 0 draws exactly the white noise."""
    from onis.data.generate import run_episode

    class Long(FakeEnv):
        def step(self, a):
            obs, r, term, trunc, info = super().step(a)
            return obs, 0.0, False, self.t >= 4000, info

    def noise(rho, sigma=0.05):
        env = Long(_DEFAULT, FakeDynamics(0.0), render_size=16)
        rec = run_episode(env, FakeExpert, 11, 4000, pool=None, render=False, noise=sigma, noise_rho=rho)
        return rec.executed[:, :3] - rec.actions[:, :3]

    white, again, red = noise(0.0), noise(0.0), noise(0.9)
    np.testing.assert_array_equal(white, again)
    for n, rho in ((white, 0.0), (red, 0.9)):
        assert abs(n.std() - 0.05) < 0.01
        lag1 = np.mean([np.corrcoef(n[:-1, k], n[1:, k])[0, 1] for k in range(3)])
        assert abs(lag1 - rho) < 0.06, (rho, lag1)


def test_determinism_byte_identical(tmp_path, monkeypatch):
    a, b = str(tmp_path / "a.h5"), str(tmp_path / "b.h5")
    generate.generate_config_dataset(_cfg(), 2, a, _env_api_override=_api())
    monkeypatch.setenv("ONIS_COMPRESS_THREADS", "0")  # no worker thread: same bytes
    generate.generate_config_dataset(_cfg(), 2, b, _env_api_override=_api())
    monkeypatch.delenv("ONIS_COMPRESS_THREADS")
    assert _sha(a) == _sha(b)
    c = str(tmp_path / "c.h5")
    generate.generate_config_dataset(_cfg(seed=1), 2, c, _env_api_override=_api())
    assert _sha(a) != _sha(c)
    # annotated + eval demos too
    for fn in (generate.generate_annotated, generate.generate_eval_demos):
        x, y = str(tmp_path / "x.h5"), str(tmp_path / "y.h5")
        fn(_cfg(), x, _env_api_override=_api())
        fn(_cfg(), y, _env_api_override=_api())
        assert _sha(x) == _sha(y)


def test_seeds_distinct_across_kinds_and_configs():
    s = {generate.derive_seed(0, k, c, t, e) for k in generate.KIND_CODES
         for c in (-1, 0, 1) for t in (0, 1) for e in (0, 1)}
    assert len(s) == len(generate.KIND_CODES) * 3 * 2 * 2


def test_failed_episodes_are_kept(tmp_path):
    p = str(tmp_path / "bad.h5")
    info = generate.generate_config_dataset(_cfg(), 0, p,
                                            _env_api_override=_api(BadExpert))
    validate_file(p)
    assert info["full_success"] == 0.0 and info["episodes"] == 2
    with h5py.File(p, "r") as f:
        g = f["data/demo_0"]
        assert not g.attrs["success"] and int(g.attrs["n_completed"]) == 0
        assert int(g.attrs["num_samples"]) == 160  # truncated at K * 40


def test_annotated_and_eval(tmp_path):
    pa, pe = str(tmp_path / "ann.h5"), str(tmp_path / "eval.h5")
    ia = generate.generate_annotated(_cfg(), pa, _env_api_override=_api())
    ie = generate.generate_eval_demos(_cfg(), pe, _env_api_override=_api())
    validate_file(pa, deep=True)
    validate_file(pe, deep=True)
    assert ia["episodes"] == 3 and ie["episodes"] == 8
    with h5py.File(pa, "r") as f:
        assert f.attrs["kind"] == "annotated" and int(f.attrs["config_id"]) == -1
        ms = [float(f[f"data/demo_{i}"].attrs["m"]) for i in range(3)]
        assert ms == [-0.3, 0.0, 0.3]  # spread over configs
        tids = [int(f[f"data/demo_{i}"].attrs["task_id"]) for i in range(3)]
        assert tids == [0, 5, 0]
        g = f["data/demo_0"]
        txt = [x.decode() for x in g["subtask_instructions"][()]]
        subs = json.loads(g.attrs["subtasks"])
        assert txt == [subs[k] for k in g["subtask_ids"][()]]
    with h5py.File(pe, "r") as f:
        assert f.attrs["kind"] == "eval_demos"
        assert sorted(int(f[f"data/demo_{i}"].attrs["task_id"]) for i in range(8)) == \
            list(range(16, 24))
        assert all(float(f[f"data/demo_{i}"].attrs["m"]) == 0.0 for i in range(8))


def test_rejects_truncated(train_file, tmp_path):
    p, _ = train_file
    q = str(tmp_path / "trunc.h5")
    shutil.copy(p, q)
    size = os.path.getsize(q)
    with open(q, "r+b") as fh:
        fh.truncate(size // 2)
    with pytest.raises(SchemaError, match="corrupt|truncat"):
        validate_file(q)
    with open(q, "r+b") as fh:
        fh.truncate(100)
    with pytest.raises(SchemaError):
        validate_file(q)
    with pytest.raises(SchemaError, match="does not exist"):
        validate_file(str(tmp_path / "nope.h5"))


def _tamper(src, dst, fn):
    shutil.copy(src, dst)
    with h5py.File(dst, "r+") as f:
        fn(f)
    return dst


@pytest.mark.parametrize("fn, pattern", [
    (lambda f: f["data/demo_1"].__delitem__("actions"), "demo_1: missing dataset 'actions'"),
    (lambda f: f["data/demo_0"].__delitem__("obs"), "missing group 'obs'"),
    (lambda f: f.attrs.__delitem__("params_hash"), "missing attribute 'params_hash'"),
    (lambda f: f["data/demo_0"].attrs.__delitem__("seed"), "missing attribute 'seed'"),
    (lambda f: (f["data/demo_0"].__delitem__("states"),
                f["data/demo_0"].create_dataset("states", data=np.zeros((5, 139), np.float32))),
     r"'states' has 139 columns; a scene's state has one of \[140, 208\]"),
    (lambda f: (f["data/demo_0"].__delitem__("w"),
                f["data/demo_0"].create_dataset("w", data=np.zeros(3, np.float64))),
     "'w' has dtype float64"),
    (lambda f: (f["data/demo_0"].__delitem__("w"),
                f["data/demo_0"].create_dataset("w", data=np.zeros(3, np.float32))),
     "lengths disagree: w"),
    (lambda f: f["data/demo_0/frame_index"].__setitem__(-1, 10 ** 6),
     "frame_index out of range"),
    (lambda f: f["data/demo_0"].attrs.__setitem__("success", np.bool_(False)),
     "success=False disagrees"),
    (lambda f: f["data"].attrs.__setitem__("n_episodes", np.int64(3)), "missing \\['demo_2'\\]"),
    (lambda f: f["data"].attrs.__setitem__("total", np.int64(1)), "attribute total=1"),
    (lambda f: f.attrs.__setitem__("kind", "foo"), "kind='foo'"),
])
def test_rejects_tampered(train_file, tmp_path, fn, pattern):
    p, _ = train_file
    q = _tamper(p, str(tmp_path / "t.h5"), fn)
    with pytest.raises(SchemaError, match=pattern):
        validate_file(q)


def test_annotated_requires_instructions(tmp_path):
    pa = str(tmp_path / "ann.h5")
    generate.generate_annotated(_cfg(), pa, _env_api_override=_api())
    q = _tamper(pa, str(tmp_path / "t.h5"),
                lambda f: f["data/demo_2"].__delitem__("subtask_instructions"))
    with pytest.raises(SchemaError, match="demo_2: missing dataset 'subtask_instructions'"):
        validate_file(q)


def test_atomic_write_leaves_nothing_on_failure(tmp_path):
    class Boom(FakeExpert):
        calls = 0

        def act(self, obs, info):
            Boom.calls += 1
            if Boom.calls > 50:
                raise KeyboardInterrupt
            return super().act(obs, info)

    p = str(tmp_path / "c.h5")
    with pytest.raises(KeyboardInterrupt):
        generate.generate_config_dataset(_cfg(), 0, p, _env_api_override=_api(Boom))
    assert os.listdir(tmp_path) == []


def test_index_and_stats(tmp_path):
    api = _api()
    paths = []
    for cid in (2, 0):
        p = str(tmp_path / f"config_{cid}.h5")
        generate.generate_config_dataset(_cfg(), cid, p, _env_api_override=api)
        paths.append(p)
    pa, pe = str(tmp_path / "ann.h5"), str(tmp_path / "eval.h5")
    generate.generate_annotated(_cfg(), pa, _env_api_override=api)
    generate.generate_eval_demos(_cfg(), pe, _env_api_override=api)
    ip = str(tmp_path / "index.json")
    idx = build_index([pe] + paths + [pa], ip)
    assert [f["kind"] for f in idx["files"]] == ["train", "train", "annotated", "eval_demos"]
    assert [f["config_id"] for f in idx["files"][:2]] == [0, 2]
    assert idx["files"][0]["path"] == "config_0.h5"
    # deterministic index
    idx2 = build_index(paths + [pa, pe], str(tmp_path / "index2.json"))
    assert idx2 == idx

    di = DatasetIndex(ip, verify=True)
    eps = list(di)
    assert len(eps) == len(di) == 4 and all(e.kind == "train" for e in eps)
    assert {e.config_id for e in eps} == {0, 2}
    assert len(list(di.episodes(kind="eval_demos"))) == 8
    assert len(list(di.episodes(kind=None))) == 4 + 3 + 8
    assert [e.task_id for e in di.episodes(task_ids=[5])] == [5, 5]
    ep = eps[0].load(["states", "frames"])
    assert ep["states"].shape == (eps[0].length, 140)
    assert ep["frames"].shape == (eps[0].frames, 16, 16, 3)
    assert ep["attrs"]["subtasks"] == list(eps[0].subtasks)
    ann = next(di.episodes(kind="annotated")).load()
    assert len(ann["subtask_instructions"]) == len(ann["states"])
    di.close()

    st = dataset_stats(ip)
    assert [c["config_id"] for c in st["configs"]] == [0, 2]
    assert st["configs"][0]["m"] == -0.3 and st["configs"][0]["expert_success"] == 1.0
    assert st["annotated"]["episodes"] == 3 and st["eval_demos"]["episodes"] == 8
    assert st["total"]["episodes"] == 15
    assert st["total"]["steps"] == sum(f["steps"] for f in idx["files"])
    assert "config 0" in format_stats(st)

    # a tampered file after indexing fails verification; a broken file fails indexing
    with h5py.File(paths[0], "r+") as f:
        f.attrs["env_name"] = "x"
    with pytest.raises(SchemaError, match="sha256"):
        DatasetIndex(ip, verify=True)
    with h5py.File(paths[0], "r+") as f:
        del f["data/demo_0/w"]
    with pytest.raises(SchemaError, match="missing dataset 'w'"):
        build_index(paths, str(tmp_path / "index3.json"))
    with pytest.raises(ValueError, match="two train files"):
        build_index([paths[1], paths[1]], str(tmp_path / "index4.json"))


def test_params_hash_reads_the_typed_sections_like_the_file():
    from onis.config import load_config

    real = load_config(ROOT / "params.yaml", "tiny")
    # the hash is of the plain values (an absent optional key stays absent): the committed
    # datasets' params_hash attributes do not move with the typed config
    assert real.data.task_ids is None and "task_ids" not in generate._plain(real.data)
    assert generate._plain(real.data) == real.get("data") and generate._plain(real.env) == real.get("env")
    # config_ids do not change a train file's hash; they do change the annotated one
    assert generate.params_hash(_cfg(config_ids=[0]), "train") == \
        generate.params_hash(_cfg(), "train")
    assert generate.params_hash(_cfg(config_ids=[0]), "annotated") != \
        generate.params_hash(_cfg(), "annotated")

def test_make_env_passes_accepted_keys():
    env = generate.make_env(_api(), _cfg(), _DEFAULT, FakeDynamics(0.0), 0)
    # FakeEnv accepts max_steps_per_subtask and w_scale; jitter is dropped silently
    assert env.max_steps == 160 and env.w_scale == 0.5


def _real_envs():
    try:
        import onis.envs as envs  # noqa: F401

        return envs if hasattr(envs, "MultiStageMetaWorld") else None
    except Exception:
        return None


@pytest.mark.skipif(_real_envs() is None, reason="onis.envs not available yet")
def test_real_env_tiny(tmp_path):
    envs = _real_envs()
    from onis.config import load_config

    cfg = load_config(ROOT / "params.yaml", "tiny", overrides={
        "env.subtasks": list(envs.DEFAULT_SUBTASKS), "env.max_steps_per_subtask": 150, "env.camera": "scene",
        "dynamics.train_m": [float(m) for m in envs.TRAIN_M_VALUES], "data.episodes_per_task": 1,
        "data.annotated_episodes": 1, "data.render_size": 64, "data.frame_stride": 10, "data.seed": 0,
        "data.config_ids": [0], "data.task_ids": [int(envs.TRAIN_TASK_IDS[0])]})
    a, b = str(tmp_path / "a.h5"), str(tmp_path / "b.h5")
    info = generate.generate_config_dataset(cfg, 0, a)
    generate.generate_config_dataset(cfg, 0, b)
    validate_file(a, deep=True)
    assert _sha(a) == _sha(b)
    assert info["episodes"] == 1 and info["steps"] > 0
    pa = str(tmp_path / "ann.h5")
    generate.generate_annotated(cfg, pa)
    validate_file(pa, deep=True)
    ip = str(tmp_path / "index.json")
    build_index([a, pa], ip)
    st = dataset_stats(ip)
    assert st["configs"][0]["episodes"] == 1
