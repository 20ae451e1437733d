"""The baselines (onis.baselines): each one's loss falls on a small synthetic dataset, each
acts through the harness's BatchPolicy interface, DT's causal masking, and the extra
tables' specs and rendering."""
from __future__ import annotations

import json
from dataclasses import replace

import numpy as np
import pytest

from conftest import ROOT
import torch

from onis.baselines import BASELINES, common
from onis.baselines.bcz import BCZFamily
from onis.baselines.dt import DTFamily
from onis.baselines.spirl import SPiRLFamily

bcz, dt, spirl = BCZFamily(), DTFamily(), SPiRLFamily()

S_DIM, D_TXT, D_VID = 140, 8, 6


def _trainset(n_eps: int = 6, T: int = 40, seed: int = 0) -> common.TrainSet:
    """Episodes whose actions depend on the state and on the episode's instruction."""
    rng = np.random.default_rng(seed)
    texts = rng.normal(size=(2, D_TXT)).astype(np.float32)
    texts /= np.linalg.norm(texts, axis=1, keepdims=True)
    S, A, R, instr, V = [], [], [], [], []
    for e in range(n_eps):
        k = e % 2
        s = rng.normal(size=(T, S_DIM)).astype(np.float32)
        a = np.tanh(s[:, :4] * (1 if k else -1)).astype(np.float32)
        sub = (np.arange(T) >= T // 2).astype(np.int8)
        S.append(s), A.append(a), R.append(common.returns_to_go(sub, 2, 2)), instr.append(k)
        v = rng.normal(size=D_VID).astype(np.float32) + 3 * k
        V.append(v / np.linalg.norm(v))
    return common.TrainSet(S, A, R, np.array(instr), np.stack(V), ["a", "b"], texts, "test")


def _Cfg(**extra):
    """The real params (tiny) with small networks for these unit tests (``extra``: more overrides)."""
    from onis.config import load_config

    small = {"baselines.bcz.subtraj_len": 4, "baselines.bcz.n_layers": 2, "baselines.bcz.hidden": 32,
             "baselines.bcz.policy_layers": 2, "baselines.bcz.policy_hidden": 32,
             "baselines.bcz.action_history_dropout": 0.5,
             "baselines.dt.embed_dim": 32, "baselines.dt.n_layers": 2, "baselines.dt.n_heads": 4,
             "baselines.dt.dropout": 0.1, "baselines.dt.context_len": 6, "baselines.dt.return_bins": 13,
             "baselines.dt.expert_kappa": 10.0,
             "baselines.spirl.subtraj_len": 5, "baselines.spirl.skill_dim": 4, "baselines.spirl.encoder_fc_layers": 1,
             "baselines.spirl.hidden": 32, "baselines.spirl.n_layers": 3, "baselines.spirl.prior_layers": 2,
             "baselines.spirl.prior_hidden": 32, "baselines.spirl.beta": 5e-4, "baselines.spirl.encoder": "lstm",
             "env.max_steps_per_subtask": 20}
    return load_config(ROOT / "params.yaml", "tiny", overrides={**small, **extra})


def _first_last(curves, k=10):
    x = np.asarray(curves["loss"])
    return x[:k].mean(), x[-k:].mean()


@pytest.mark.parametrize("name", ["bcz", "dt", "mgdt", "spirl_video", "spirl_language"])
def test_each_baseline_loss_falls(name):
    torch.set_num_threads(1)
    torch.manual_seed(0)
    ts, cfg = _trainset(), _Cfg()
    spec = BASELINES[{"dt": "dt_language", "mgdt": "mgdt_language"}.get(name, name)]
    batch, lr = (16, 1e-3) if spec.family == "dt" else (32, 3e-3)
    model = spec.impl.build(cfg, ts, spec)
    curves = spec.impl.train(model, ts, spec, batch, 120, lr, 0)
    first, last = _first_last(curves)
    assert last < 0.8 * first, (name, first, last)
    if name.startswith("spirl"):   # the reconstruction by the primitive policy
        rec = np.asarray(curves["rec"])
        assert rec[-10:].mean() < 0.5 * rec[:10].mean()
    assert not model.training


@pytest.mark.parametrize("name", ["bcz", "dt_language", "spirl_video"])
def test_each_baseline_deploys_the_ema_and_the_best_validated_weights(name):
    """The baselines train with the same step policy as pi_tr: the deployed
    weights are the EMA's, and with selection those validated best (= a run of that length)."""
    from onis.train import Selection

    torch.set_num_threads(1)
    ts, cfg, spec = _trainset(), _Cfg(), BASELINES[name]
    batch, lr = (16, 1e-3) if spec.family == "dt" else (32, 3e-3)

    def run(steps, ema, every=0, validate=None):
        torch.manual_seed(0)
        model = spec.impl.build(cfg, ts, spec)
        sel = Selection((model,), steps, ema=ema, every=every, validate=validate)
        curves = spec.impl.train(model, ts, spec, batch, steps, lr, 0, select=sel)
        return model, curves, sel.finish()

    plain, c0, _ = run(30, 0.0)
    avg, c1, _ = run(30, 0.9)
    assert c0["loss"] == c1["loss"]                     # the same run ...
    p0, p1 = (torch.cat([p.flatten() for p in m.parameters()]) for m in (plain, avg))
    assert not torch.allclose(p0, p1)                   # ... other deployed weights
    scores, seen = iter([0.2, 0.9, 0.1]), []

    def validate(snap):
        assert not snap[0].training                     # scored in eval mode, a copy
        seen.append(torch.cat([p.detach().flatten() for p in snap[0].parameters()]))
        return next(scores)

    best, _, hist = run(30, 0.9, every=10, validate=validate)
    assert hist["val_step"] == [10, 20, 30] and hist["selected_step"] == 20
    short, _, _ = run(20, 0.9)
    got = torch.cat([p.flatten() for p in best.parameters()])
    torch.testing.assert_close(got, seen[1])
    torch.testing.assert_close(got, torch.cat([p.flatten() for p in short.parameters()]))
    assert not best.training


def test_dt_causal_mask_keeps_step_t_from_seeing_step_t_plus_1():
    torch.manual_seed(0)
    for multigame in (False, True):
        m = dt.build(_Cfg(), _trainset(2), replace(BASELINES["dt_video"], multigame=multigame)).eval()
        B, L = 2, 6
        s, a = torch.randn(B, L, S_DIM), torch.randn(B, L, 4)
        R, t, ctx = torch.rand(B, L), torch.arange(L)[None].expand(B, -1), torch.randn(B, D_VID)
        out = m(s, ctx, a, R, t)
        for k in range(L - 1):   # perturb everything of steps > k
            s2, a2, R2 = s.clone(), a.clone(), R.clone()
            s2[:, k + 1:] += 5.0
            a2[:, k + 1:] -= 3.0
            R2[:, k + 1:] = 1.0 - R2[:, k + 1:]
            out2 = m(s2, ctx, a2, R2, t)
            assert torch.allclose(out["action"][:, :k + 1], out2["action"][:, :k + 1], atol=1e-5)
            assert not torch.allclose(out["action"][:, k + 1:], out2["action"][:, k + 1:], atol=1e-5)
            if multigame:
                assert torch.allclose(out["return_logits"][:, :k + 1], out2["return_logits"][:, :k + 1], atol=1e-5)
        # the action of step k does not see a_k itself
        a3 = a.clone()
        a3[:, 2] += 4.0
        assert torch.allclose(out["action"][:, 2], m(s, ctx, a3, R, t)["action"][:, 2], atol=1e-5)


def _demo_of(modality):
    from onis.evaluate.agent import DemoContext
    from onis.evaluate.demos import instruction

    rng = np.random.default_rng(0)

    def of(sp):
        if modality == "language":
            return DemoContext("language", instruction=instruction(sp.subtasks))
        return DemoContext("video", frame_emb=rng.normal(size=(7, D_VID)).astype(np.float32),
                           frame_index=np.arange(7) * 5, steps=35)

    return of


def _text_embed(s: str) -> np.ndarray:
    v = np.random.default_rng(len(s)).normal(size=D_TXT).astype(np.float32)
    return v / np.linalg.norm(v)


@pytest.mark.parametrize("name", sorted(BASELINES))
def test_each_baseline_acts_through_the_harness(name):
    from onis.baselines import baseline
    from onis.envs import EVAL_TASK_IDS
    from onis.evaluate.harness import BatchPolicy, episode_specs, run_cell

    torch.set_num_threads(1)
    v, ts, cfg = baseline(name), _trainset(2), _Cfg()
    mod = v.impl
    model = mod.build(cfg, ts, v)
    model.set_norm(*ts.state_stats())
    specs = episode_specs(task_ids=EVAL_TASK_IDS[:1], Ks=(2,), levels=("high",), episodes=2)
    for modality in v.modalities:
        pol = mod.policy(model, modality, _demo_of(modality), _text_embed)
        assert isinstance(pol, BatchPolicy)
        res = run_cell(pol, specs, env_kwargs={"max_steps": 12})
        assert [r.steps for r in res] == [12, 12]
        assert list(pol.t) == [12, 12]
        assert np.abs(pol.actions[:, :12]).max() <= 1.0 and np.abs(pol.actions[:, :12]).sum(-1).min() > 0


def test_spirl_policy_redraws_the_skill_every_h_steps():
    from onis.envs import EVAL_TASK_IDS
    from onis.evaluate.harness import episode_specs, run_cell

    ts = _trainset(2)
    model = spirl.build(_Cfg(), ts, BASELINES["spirl_video"])
    model.set_norm(*ts.state_stats())
    calls = []
    prior = model.skill_prior
    model.skill_prior = lambda s, c: (calls.append(len(s)), prior(s, c))[1]
    specs = episode_specs(task_ids=EVAL_TASK_IDS[:1], Ks=(1,), levels=("stationary",), episodes=2)
    run_cell(spirl.policy(model, "video", _demo_of("video")), specs, env_kwargs={"max_steps": 12})
    assert calls == [2, 2, 2]            # steps 0, 5, 10 with H = 5


def test_returns_to_go_from_subtask_progress():
    r = common.returns_to_go(np.array([0, 0, 1, 1, 2, 3]), 4, 4)
    assert np.allclose(r, [1, 1, 0.75, 0.75, 0.5, 0.25])
    assert np.allclose(common.returns_to_go(np.array([0, 1]), 1, 2), [0.5, 0.0])   # failed episode


def test_checkpoint_roundtrip(tmp_path):
    ts = _trainset(2)
    model = dt.build(_Cfg(), ts, BASELINES["mgdt_language"])
    model.set_norm(*ts.state_stats())
    p = tmp_path / "mgdt_language.pt"
    common.save_checkpoint(str(p), dt.name, model, model.arch, variant="mgdt_language")
    m2, ck = dt.load(str(p))
    assert m2.multigame and ck["variant"] == "mgdt_language"
    assert torch.equal(m2.state_mean, model.state_mean)
    with pytest.raises(ValueError, match="not a bcz"):
        bcz.load(str(p))


def test_unseen_stationary_specs_and_extra_tables(tmp_path):
    from onis.config import load_config
    from onis.evaluate.stage import unseen_stationary_specs
    from onis.report.oneshot import load_results, multi_dt_table, unseen_stationary_table

    cfg = load_config("params.yaml", profile="paper")
    specs = unseen_stationary_specs(cfg)
    assert {s.level for s in specs} == {"stationary"} and all(s.b == 0 for s in specs)
    assert all(-0.6 <= s.m <= 0.0 for s in specs) and min(s.m for s in specs) < -0.45
    assert {s.K for s in specs} == {1, 2, 4}
    assert all(sum(s.K == K for s in specs) == 48 for K in (1, 2, 4))

    def write(name, method, specs_name, rows):
        p = tmp_path / name
        eps = [{"K": 1, "level": "stationary", "score": s, "success": s == 1.0, "steps": 10} for s in rows]
        p.write_text(json.dumps({"method": method, "modality": "language", "specs": specs_name, "episodes": eps}))
        return str(p)

    half = [1.0, 0.0, 1.0, 0.0]       # 2 of 4 episodes: the exact interval [7, 93]
    paths = [write("a.json", "Multi-DT", "oneshot", half), write("b.json", "L-DT", "unseen_stationary", half)]
    t = multi_dt_table(load_results(paths))
    assert "| K | non-st. | Multi-DT | L-DT | BC-Z | U-OnIS | S-OnIS |" in t
    assert "| 1 | stationary | 50.0 [7, 93] (100.0) |" in t
    u = unseen_stationary_table(load_results(paths, specs="unseen_stationary"))
    assert "| 1 | 50.0 [7, 93] (57.8) |" in u
    assert "– (94.8)" in u
    # an unseen-dynamics result never enters Tables 1/2
    assert ("language", "L-DT") not in load_results(paths)


def test_each_family_reads_its_own_section_of_the_real_params():
    """Every registered family is a BaselineFamily named as its registry key, owns the params
    section of that name, and every trained baseline names a registered family."""
    from onis.baselines.family import BaselineFamily
    from onis.baselines.registry import BASELINES, FAMILIES, family
    from onis.config import load_config

    cfg = load_config(ROOT / "params.yaml", "tiny")
    for name in FAMILIES:
        fam = family(name)
        assert isinstance(fam, BaselineFamily) and fam.name == name
        assert fam.params(cfg) is getattr(cfg.baselines, name)
        assert {"batch_size", "steps", "lr"} <= set(fam.params(cfg).to_dict())
    assert {spec.family for spec in BASELINES.values()} <= set(FAMILIES)
    with pytest.raises(ValueError, match="unknown baseline family"):
        family("nope")


def test_a_family_must_implement_the_interface():
    from onis.baselines.family import BaselineFamily

    class Half(BaselineFamily):
        name = "half"

        def build(self, cfg, ts, spec):
            return None

    with pytest.raises(TypeError, match="abstract"):
        Half()


def test_action_histories_read_the_executed_actions_labels_the_recorded():
    """DART data: BC-Z's history and DT's action tokens hold the actions sent to the env (as at
    deployment, where they are the policy's own), the regression targets the expert's labels."""
    import dataclasses

    ts = _trainset()
    X = [a + 0.25 for a in ts.actions]
    noisy = dataclasses.replace(ts, executed=X)
    mean, std = ts.state_stats()
    w = common.Steps(noisy, 3, mean, std).window(torch.arange(20), torch.arange(-3, 1))
    clean = common.Steps(ts, 3, mean, std).window(torch.arange(20), torch.arange(-3, 1))
    assert torch.equal(w["a"], clean["a"]) and torch.equal(clean["x"], clean["a"])
    real = w["valid"]
    torch.testing.assert_close(w["x"][real], w["a"][real] + 0.25)


def test_prefix_views_of_the_train_set(tiny_run, monkeypatch):
    """baselines.prefixes: each train episode also as its k-subtask prefixes -- cut one step after the
    k-th subtask reward, with the first k clauses, the video up to the cut and the returns-to-go of a
    k-subtask task; without it, the episodes only (what the baselines have always read)."""
    from onis.clip import load_backbone
    from onis.data.index import DatasetIndex
    from onis.data.instructions import split_clauses

    repo, _, _ = tiny_run
    monkeypatch.chdir(repo)   # backbone.json names its weights relative to the repository
    emb = {p.stem.removeprefix("emb_"): str(p) for p in (repo / "results" / "clip").glob("emb_cfg*.h5")}
    bb = load_backbone("results/clip/backbone.json")
    index = "results/data/index.json"
    eps = list(DatasetIndex(index))
    plain = common.load_train_set(index, emb, bb)
    views = common.load_train_set(index, emb, bb, prefixes=True)
    assert len(plain.states) == len(eps)
    i = 0
    for e, ep in enumerate(eps):
        b = ep.load(["skill_boundaries"])["skill_boundaries"]
        n = 1 + min(len(b), ep.K - 1)          # the episode, then one view per completed subtask k < K
        full = views.instructions[views.instr[i]]
        assert full == ep.instruction and np.array_equal(views.states[i], plain.states[e])
        assert np.array_equal(views.rtg[i], plain.rtg[e]) and np.allclose(views.video[i], plain.video[e])
        for k in range(1, n):
            s, r, text = views.states[i + k], views.rtg[i + k], views.instructions[views.instr[i + k]]
            assert len(s) == b[k - 1] + 1 and np.array_equal(s, plain.states[e][: len(s)])
            assert split_clauses(text) == split_clauses(ep.instruction)[:k]
            assert r[0] == 1.0 and np.isclose(r[-1], 1.0 / k)      # a k-subtask task: 1 -> 1/k before its reward
            assert not np.allclose(views.video[i + k], plain.video[e])   # the video up to the cut
        i += n
    assert i == len(views.states)


def test_film_conditioning_changes_bcz_actions_with_the_task_embedding():
    """BC-Z with ``conditioning: film``: every hidden layer is modulated by the task embedding, so
    two embeddings give two actions for the same state and history (and the modulation is
    trained: its weights move from their zero start)."""
    torch.manual_seed(0)
    ts = _trainset()
    cfg = _Cfg(**{"baselines.bcz.conditioning": "film"})
    spec = BASELINES["bcz"]
    model = spec.impl.build(cfg, ts, spec)
    assert model.conditioning == "film" and hasattr(model.policy, "film")
    assert model.policy.film.weight.abs().sum() == 0          # starts as the unconditioned MLP
    spec.impl.train(model, ts, spec, 32, 60, 3e-3, 0)
    assert model.policy.film.weight.abs().sum() > 0
    s, hs, ha = torch.randn(3, S_DIM), torch.randn(3, 4, S_DIM), torch.randn(3, 4, 4)
    e0, e1 = (torch.as_tensor(ts.texts[k]).expand(3, -1) for k in (0, 1))
    with torch.no_grad():
        assert not torch.allclose(model(s, hs, ha, e0), model(s, hs, ha, e1), atol=1e-4)


def test_the_reference_dt_optimiser_warms_up_decays_and_clips():
    """fit's AdamW + warm-up + clipping: the first step of a warm-up of n moves the weights by
    about lr / n (Adam's first step is lr per weight), a clip bounds what the gradient feeds the
    optimiser, and weight decay shrinks weights that get no gradient."""
    from onis.train import fit

    def moved(**kw):
        torch.manual_seed(0)
        w = torch.nn.Parameter(torch.ones(5))
        fit([([w], 0.1)], lambda i: ((w * torch.arange(5.0)).sum() * 0.0 + (w[:4] ** 2).sum(), {}), 1, "t",
            progress=False, **kw)
        return (1.0 - w.detach())

    plain, warm = moved(), moved(warmup_steps=10)
    torch.testing.assert_close(plain[:4], torch.full((4,), 0.1))
    torch.testing.assert_close(warm[:4], torch.full((4,), 0.01))
    assert plain[4] == 0 and moved(weight_decay=0.5)[4] > 0      # decoupled decay of an idle weight
    g = torch.nn.Parameter(torch.ones(3))
    fit([([g], 1.0)], lambda i: ((g * 100.0).sum(), {}), 1, "t", progress=False, grad_clip=1e-3,
        weight_decay=1e-9)
    assert torch.all(g < 1.0)                                     # clipped, still a step


def test_bf16_training_casts_the_forward_pass_only():
    """fit(precision="bf16"): the step's matmuls run in bfloat16 (the output of a linear layer is
    bf16 inside the step), the loss and the weights stay float32, and training still learns."""
    from onis.train import fit

    torch.manual_seed(0)
    lin = torch.nn.Linear(8, 1)
    x, y = torch.randn(64, 8), torch.randn(64, 1)
    seen = []

    def step(i):
        out = lin(x)
        seen.append(out.dtype)
        return ((out.float() - y) ** 2).mean(), {}

    c = fit([(lin.parameters(), 1e-2)], step, 50, "t", progress=False, precision="bf16")
    assert seen[0] == torch.bfloat16 and lin.weight.dtype == torch.float32 and c["loss"][-1] < c["loss"][0]
    fit([(lin.parameters(), 1e-2)], step, 1, "t", progress=False)
    assert seen[-1] == torch.float32                                # the default: float32
    with pytest.raises(ValueError, match="precision"):
        fit([(lin.parameters(), 1e-2)], step, 1, "t", progress=False, precision="fp16")


@pytest.mark.parametrize("native", [False, True])
def test_auto_precision_takes_bf16_only_where_the_cpu_computes_it_natively(native, monkeypatch):
    """precision="auto": bf16 autocast on a CPU with AVX-512 BF16 or AMX, float32 on one without
    (where torch emulates bf16, ~10x slower a DT step); explicit values are kept as they are."""
    from onis.train import fit
    from onis.utils import device

    monkeypatch.setattr(torch.cpu, "_is_avx512_bf16_supported", lambda: native)
    monkeypatch.setattr(torch.cpu, "_is_amx_tile_supported", lambda: False)
    assert device.precision("auto", "cpu") == ("bf16" if native else "fp32")
    assert device.precision("fp32", "cpu") == "fp32" and device.precision("bf16", "cpu") == "bf16"
    lin, seen = torch.nn.Linear(4, 1), []

    def step(i):
        out = lin(torch.ones(2, 4))
        seen.append(out.dtype)
        return out.float().mean(), {}

    fit([(lin.parameters(), 1e-2)], step, 1, "t", progress=False, precision="auto")
    assert seen == [torch.bfloat16 if native else torch.float32]
    with pytest.raises(ValueError, match="allowed: auto, fp32, bf16"):
        device.precision("fp16", "cpu")


def test_selection_stops_training_when_two_validations_agree():
    """The convergence rule: two consecutive validation scores within ``converge_delta`` (from
    ``min_steps`` on) stop the loop at that validation; without it every step runs."""
    from onis.train import Selection, fit

    def run(scores, **kw):
        w = torch.nn.Parameter(torch.ones(2))
        it = iter(scores)
        sel = Selection((torch.nn.Linear(1, 1),), 100, every=10, validate=lambda snap: next(it), **kw)
        calls = []
        fit([([w], 0.01)], lambda i: (calls.append(i) or (w ** 2).sum(), {}), 100, "t", select=sel, progress=False)
        return len(calls), sel.finish()

    n, hist = run([0.1, 0.3, 0.31, 0.5] + [0.0] * 6, converge_delta=0.03)
    assert n == 30 and hist["val_step"] == [10, 20, 30] and hist["selected_step"] == 30
    n, _ = run([0.1, 0.11, 0.3, 0.31] + [0.0] * 6, converge_delta=0.03, min_steps=25)
    assert n == 40                                                # 0.10 ~ 0.11 came before min_steps
    n, _ = run([0.1, 0.11, 0.3, 0.31] + [0.0] * 6)
    assert n == 100


def test_task_pairing_conditions_a_sample_on_another_demonstration_of_its_task():
    """``baselines.video_pairing: task``: a training sample's video is that of a random train
    episode with the same instruction (task and prefix), not always its own; ``episode``: its own.
    Language is the same within a task either way."""
    ts = _trainset(n_eps=8)
    own = ts.demonstrations("video", 0)
    e = torch.arange(8).repeat(50)
    torch.testing.assert_close(own(e), torch.as_tensor(ts.video)[e])
    ts.pairing = "task"
    got = ts.demonstrations("video", 0)(e)
    video = torch.as_tensor(ts.video)
    src = torch.cdist(got, video).argmin(1)                        # which episode's video each sample got
    assert torch.equal(torch.as_tensor(ts.instr)[src], torch.as_tensor(ts.instr)[e])   # same task
    assert (src != e).float().mean() > 0.5                           # mostly another episode's (4 per task)
    assert len(set(src[e == 0].tolist())) == 4                       # every episode of the task drawn
    torch.testing.assert_close(ts.demonstrations("language", 0)(e), torch.as_tensor(ts.texts[ts.instr])[e])
    ts.pairing = "other"
    with pytest.raises(ValueError, match="video pairing"):
        ts.demonstrations("video", 0)


def test_fast_dropout_drops_p_of_the_elements_and_keeps_the_mean():
    """DT's dropout (onis.nn.FastDropout): drop rate p, survivors scaled by 1 / (1 - p) (the mean
    kept), a fresh mask per call, identity in eval mode."""
    from onis.nn import FastDropout

    torch.manual_seed(0)
    d = FastDropout(0.1)
    x = torch.ones(400, 1000)
    y = d(x)
    assert abs(float((y == 0).float().mean()) - 0.1) < 0.002
    torch.testing.assert_close(y[y != 0], torch.full_like(y[y != 0], 1 / 0.9))
    assert abs(float(y.mean()) - 1.0) < 0.005
    assert not torch.equal(d(x) == 0, y == 0)
    assert torch.equal(d.eval()(x), x)
    assert torch.equal(FastDropout(0.0).train()(x), x)


def test_validation_specs_take_other_train_tasks_never_eval_tasks():
    from onis.constants import EVAL_TASK_IDS, TRAIN_TASK_IDS
    from onis.evaluate.selection import validation_specs

    cfg = _Cfg()
    from onis.constants import task_set

    assert {s.task_id for s in validation_specs(cfg, cfg.baselines.selection)} == set(task_set("standard").seen_tasks(cfg.evaluation.tasks))
    assert {s.task_id for s in validation_specs(cfg, cfg.baselines.selection, TRAIN_TASK_IDS)} == set(TRAIN_TASK_IDS)
    with pytest.raises(ValueError, match="not train tasks"):
        validation_specs(cfg, cfg.baselines.selection, [EVAL_TASK_IDS[0]])


@pytest.mark.parametrize("name", ["dt_language", "mgdt_language", "spirl_video", "spirl_language"])
def test_context_norm_standardises_the_conditioning_the_model_concatenates(name):
    """``baselines.context_norm``: the train contexts come out of ``norm_ctx`` with mean 0 and std 1
    per dimension, the model's output reads the normalised context, and off it is the identity."""
    torch.set_num_threads(1)
    ts, cfg, spec = _trainset(), _Cfg(), BASELINES[name]
    ctx = torch.as_tensor(ts.context(spec.train_modality))
    on, off = (spec.impl.build(cfg, ts, spec) for _ in range(2))
    off.load_state_dict(on.state_dict())
    spec.impl.train(on, ts, spec, 8, 0, 1e-3, 0, context_norm=True)
    spec.impl.train(off, ts, spec, 8, 0, 1e-3, 0)
    torch.testing.assert_close(off.norm_ctx(ctx), ctx)
    z = on.norm_ctx(ctx)
    torch.testing.assert_close(z.mean(0), torch.zeros(ctx.shape[1]), atol=1e-5, rtol=0)
    torch.testing.assert_close(z.std(0, unbiased=False), torch.ones(ctx.shape[1]), atol=1e-4, rtol=0)
    s = torch.as_tensor(ts.states[0][None, :4])
    with torch.no_grad():
        if spec.family == "dt":
            a, R, t = torch.zeros(1, 4, 4), torch.ones(1, 4), torch.arange(4)[None]
            y_on, y_off = (m(s, ctx[:1], a, R, t)["action"] for m in (on, off))
        else:
            y_on, y_off = (m.skill_prior(s[:, 0], ctx[:1])[0] for m in (on, off))
    assert not torch.allclose(y_on, y_off)
    ck = {k: v for k, v in on.state_dict().items() if k.startswith("ctx_")}
    assert set(ck) == {"ctx_mean", "ctx_std"}            # saved with the weights
