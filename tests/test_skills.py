"""Semantic skills (onis.skills): losses, gradients, VQ, labels, decoder -- offline, small."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from onis.nn import VectorQuantizer
from onis.skills import evaluate as skills_eval
from onis.skills import windows
from onis.utils.seeding import setup_torch
from onis.skills.decoder import SkillDecoder
from onis.skills.decoder import train as train_decoder
from onis.skills.u_onis import TrainData, UOnISModel
from onis.skills.u_onis import train as train_u


@pytest.fixture(autouse=True)
def _one_thread():
    """Small ops: one thread is faster (and never oversubscribes a busy 2-core machine)."""
    n = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(n)


def _first_last(curve, k=5):
    return float(np.mean(curve[:k])), float(np.mean(curve[-k:]))


# --------------------------------------------------------------------------- labels
def test_done_labels_on_a_hand_made_sequence():
    z = np.array([0] * 20 + [1] * 20 + [2] * 10)
    done = windows.done_labels(z, 5)
    # changes between i and i+1 at i = 19 and i = 39 -> done on [14, 24] and [34, 44]
    want = np.zeros(50, np.uint8)
    want[14:25] = 1
    want[34:45] = 1
    np.testing.assert_array_equal(done, want)
    # a change near the ends is clipped to the episode
    np.testing.assert_array_equal(windows.done_labels(np.array([0, 1, 1, 1, 1, 1, 1, 1]), 2),
                                  [1, 1, 1, 0, 0, 0, 0, 0])
    assert windows.done_labels(np.zeros(7), 5).sum() == 0
    np.testing.assert_array_equal(windows.segment_starts(np.array([3, 3, 1, 1, 1, 3])), [0, 0, 2, 2, 2, 5])
    assert windows.collapse([0, 0, 1, 1, 0]) == [0, 1, 0]


def test_ground_truth_windows_and_boundary_matching():
    sid = np.array([0] * 10 + [1] * 10)
    # S-OnIS: middle step of v_{t:t+H}, H = 4 -> t + 1 (truncated at the end)
    gt = windows.ground_truth(sid, ["b", "a"], ["a", "b"], "s_onis", 4)
    assert gt[8] == 1 and gt[9] == 0 and gt[19] == 0  # subtask "b" is skill 1, "a" skill 0
    assert skills_eval.true_boundaries(gt) == [8]
    np.testing.assert_array_equal(windows.ground_truth(sid, ["b", "a"], ["a", "b"], "u_onis", 4), [1] * 10 + [0] * 10)
    assert skills_eval.predicted_boundaries(np.array([0, 1, 1, 1, 0, 0, 1, 0], bool)) == [2, 6]
    assert skills_eval.match_boundaries([2, 6, 30], [3, 20], 5) == 1
    assert skills_eval.match_boundaries([2, 4], [3], 5) == 1  # one to one
    w = windows.state_windows(np.arange(5, dtype=np.float32)[:, None], 3)
    np.testing.assert_array_equal(w[0, :, 0], [0, 0, 0])
    np.testing.assert_array_equal(w[4, :, 0], [2, 3, 4])


def test_centred_labels_switch_where_the_windows_middle_switches():
    """label_at: middle -- step j is labelled by the window centred on it, so a label switches
    where the video does, not H/2 steps early; start is the identity (the paper)."""
    T, H = 20, 6
    np.testing.assert_array_equal(windows.window_of_step(T, H, "start"), np.arange(T))
    d = windows.described_step(T, H, "middle")
    w = windows.window_of_step(T, H, "middle")
    assert d[0] == 2 and d[-1] == T - 1 and (np.diff(d) >= 0).all()
    # every step from the first described one on is labelled by a window that describes it
    for j in range(d[0], T):
        assert d[w[j]] <= j and (w[j] == T - 1 or d[w[j] + 1] > j or d[w[j] + 1] == d[w[j]])
    assert (w[: d[0] + 1] == 0).all()
    # a subtask switch at step 10: the window-start labels (what a window mostly shows = its
    # middle) switch at 10 - 2; re-indexed by window_of_step they switch at 10
    sid = np.array([0] * 10 + [1] * 10)
    shown = sid[d]                      # the subtask each window v_{t:t+H} shows
    assert np.flatnonzero(np.diff(shown))[0] + 1 == 8
    np.testing.assert_array_equal(shown[w], sid)
    with pytest.raises(ValueError, match="label_at"):
        windows.described_step(T, H, "end")


# --------------------------------------------------------------------------- VQ
def test_vq_straight_through_passes_gradients_and_uses_several_codes():
    torch.manual_seed(0)
    vq = VectorQuantizer(20, 10)
    z = torch.randn(256, 10, requires_grad=True)
    out = vq(z)
    (out.z_q * torch.arange(10.0)).sum().backward()
    np.testing.assert_allclose(z.grad.numpy(), np.tile(np.arange(10.0), (256, 1)))  # identity gradient
    assert torch.unique(out.indices).numel() >= 5
    vq.zero_grad()
    vq(z.detach()).loss.backward()
    assert vq.codebook.weight.grad.abs().sum() > 0  # the codebook term reaches the codes


# --------------------------------------------------------------------------- S-OnIS
def _prompt_learner():
    """The real CoOp prompt learner on the `random` backbone (tiny open_clip model)."""
    clip = pytest.importorskip("onis.clip")
    from onis.clip.prompt import PromptLearner

    bb = clip.load_backbone({"name": "random"})
    texts = ["slide puck", "close drawer", "push button", "open door"]
    torch.manual_seed(0)
    return bb, PromptLearner(bb, texts, n_ctx=4)


def test_s_onis_prompt_loss_falls_and_only_theta_p_learns():
    from onis.skills.s_onis import SOnIS, _fit_prompt

    bb, pl = _prompt_learner()
    g = np.random.default_rng(0)
    D = bb.embed_dim
    centres = g.normal(size=(4, D))
    Y = np.repeat(np.arange(4), 50)
    X = centres[Y] + 0.3 * g.normal(size=(200, D))
    X = (X / np.linalg.norm(X, axis=1, keepdims=True)).astype(np.float32)
    frozen = {k: v.clone() for k, v in bb.model.state_dict().items()}
    ctx0 = pl.ctx.detach().clone()
    curves = _fit_prompt(pl, X, Y, batch=64, steps=60, lr=2e-2, alpha=1.0, seed=0, desc="test")
    first, last = _first_last(curves["loss"])
    assert last < first - 0.05, (first, last)
    assert not torch.equal(pl.ctx.detach(), ctx0)
    for k, v in bb.model.state_dict().items():
        assert torch.equal(v, frozen[k]), f"backbone parameter {k} changed"
    enc = SOnIS(z_L=pl().detach().numpy(), skill_names=["slide puck", "close drawer", "push button", "open door"],
                instructions=[], H=30)
    text_enc = lambda c: pl.encode_with_prompt(c).detach().numpy()  # noqa: E731
    assert enc.encode_language("open door, then slide puck", text_enc) == [3, 0]
    assert (enc.encode_video(X) == Y).mean() > 0.4


# --------------------------------------------------------------------------- U-OnIS
def _toy_episodes(n_instr=3, n_ep=12, T=40, S=6, D=8, seed=0):
    """Each instruction has its own action rule; video tokens identify the instruction."""
    g = np.random.default_rng(seed)
    rules = g.normal(size=(n_instr, S, 2))
    vids = g.normal(size=(n_instr, 4, D))
    eps = []
    for e in range(n_ep):
        k = e % n_instr
        s = g.normal(size=(T, S)).astype(np.float32)
        eps.append({"states": s, "actions": np.tanh(s @ rules[k]).astype(np.float32),
                    "video": vids[k] + 0.05 * g.normal(size=(4, D)), "instr": k})
    texts = torch.from_numpy(g.normal(size=(n_instr, 5)).astype(np.float32))
    return eps, texts


def _toy_model(S=6, D=8, A=2, H=5, seed: int | None = 0):
    if seed is not None:   # None: initialised from the torch RNG as it stands
        torch.manual_seed(seed)
    return UOnISModel(text_dim=5, video_dim=D, state_dim=S, action_dim=A, H=H, n_video_tokens=4, d_model=16,
                      n_heads=4, n_layers=1, codebook_size=20, codebook_dim=10, bc_hidden=32, bc_layers=2)


def test_u_onis_losses_fall():
    eps, texts = _toy_episodes()
    data = TrainData(eps, H=5)
    model = _toy_model()
    curves = train_u(model, data, texts, batch=64, steps=150, lr=3e-3, alpha=1.0, seed=0, desc="test")
    for k in ("bc", "con"):
        first, last = _first_last(curves[k], 10)
        assert last < first, (k, first, last)
    assert max(curves["codes_used"]) >= 2


def test_contrastive_loss_gives_no_gradient_to_theta_l():
    eps, texts = _toy_episodes()
    data = TrainData(eps, H=5)
    model = _toy_model()
    model.state_mean.copy_(data.mean)
    model.state_std.copy_(data.std)
    # spread the codebook so that several codes (hence valid negatives) occur
    with torch.no_grad():
        model.vq.codebook.weight.normal_()
    idx = torch.arange(0, len(data), 3)
    video, S, s_t, a_t, pos = data.batch(idx, model)
    out = model.losses(texts, pos, video, S, s_t, a_t)
    assert float(out.con.detach()) != 0.0
    out.con.backward()
    gl = [p.grad for p in model.theta_l.parameters()]
    assert all(g is None or float(g.abs().sum()) == 0.0 for g in gl)
    assert model.vq.codebook.weight.grad is None or float(model.vq.codebook.weight.grad.abs().sum()) == 0.0
    assert sum(float(p.grad.abs().sum()) for p in model.theta_v.parameters() if p.grad is not None) > 0
    # ... while the BC loss does train theta_l through the straight-through VQ
    model.zero_grad()
    model.losses(texts, pos, video, S, s_t, a_t).bc.backward()
    assert sum(float(p.grad.abs().sum()) for p in model.theta_l.parameters() if p.grad is not None) > 0
    assert all(p.grad is None or float(p.grad.abs().sum()) == 0.0 for p in model.theta_v.parameters())


def test_u_onis_inference_shapes():
    eps, texts = _toy_episodes()
    model = _toy_model()
    st = torch.from_numpy(eps[0]["states"])
    codes = model.encode_language(texts[0], st)
    assert codes.shape == (40,) and int(codes.min()) >= 0 and int(codes.max()) < 20
    v = torch.from_numpy(eps[0]["video"].astype(np.float32))
    assert model.encode_video(v, st, texts).shape == (40,)


def test_instruction_context_clauses_sentence_and_prefix_views():
    from onis.data.prefixes import episode_views, instruction_prefix
    from onis.skills.u_onis import instruction_context

    emb = {"slide puck": np.ones(3), "open door": np.full(3, 2.0), "slide puck, then open door": np.full(3, 5.0)}
    c = instruction_context("slide puck, then open door", emb.__getitem__, "clauses", 4)
    assert c.shape == (4, 3) and (c[0] == 1).all() and (c[1] == 2).all() and (c[2:] == 0).all()
    s = instruction_context("slide puck, then open door", emb.__getitem__, "sentence", 1)
    assert s.shape == (1, 3) and (s == 5).all()
    with pytest.raises(ValueError, match="at most 1"):
        instruction_context("slide puck, then open door", emb.__getitem__, "clauses", 1)
    assert instruction_prefix("slide puck, then close drawer, then push button", 2) == "slide puck, then close drawer"
    # views: the episode, then its k-prefixes cut after the step whose action completed subtask k (the reward)
    assert episode_views(100, [9, 29, 59, 99], 4, True) == [(4, 100), (1, 10), (2, 30), (3, 60)]
    assert episode_views(80, [9, 29], 4, True) == [(4, 80), (1, 10), (2, 30)]     # failed after 2 subtasks
    assert episode_views(100, [9, 29, 59, 99], 4, False) == [(4, 100)]


def test_hold_gives_each_step_the_code_of_its_anchor():
    """skills.u_onis.hold: step t carries the code of the window ending at its anchor -- t (step),
    H * (t // H) (horizon), the first step after the last subtask reward (reward) -- in labelling
    (encode_language) and in training (TrainData's windows)."""
    from onis.skills.u_onis import code_anchors

    assert code_anchors(7, "step", 3).tolist() == list(range(7))
    assert code_anchors(7, "horizon", 3).tolist() == [0, 0, 0, 3, 3, 3, 6]
    assert code_anchors(8, "reward", 3, boundaries=[2, 5]).tolist() == [0, 0, 0, 3, 3, 3, 6, 6]
    assert code_anchors(6, "reward", 3, boundaries=[2, 5]).tolist() == [0, 0, 0, 3, 3, 3]   # last reward at the end
    eps, texts = _toy_episodes()
    horizon = _toy_model().eval()
    horizon.hold = "horizon"             # H = 5
    per_step = _toy_model().eval()       # the same weights (same seed), a code at every step
    with torch.no_grad():
        horizon.vq.codebook.weight.normal_()
        per_step.vq.codebook.weight.copy_(horizon.vq.codebook.weight)
    st = torch.from_numpy(eps[0]["states"])
    z1, z5 = per_step.encode_language(texts[0], st), horizon.encode_language(texts[0], st)
    starts = torch.as_tensor(code_anchors(len(st), "horizon", 5))
    assert torch.equal(z5, z1[starts]) and len(set(z5[:5].tolist())) == 1
    anch = code_anchors(len(st), "reward", 5, boundaries=[12, 30])
    assert torch.equal(per_step.encode_language(texts[0], st, anchors=anch), z1[torch.as_tensor(anch)])
    data = TrainData([{**e, "anchor": code_anchors(len(e["states"]), "horizon", 5)} for e in eps], H=5)
    ref = TrainData(eps, H=5)
    idx = torch.arange(0, 12)
    assert torch.equal(data.batch(idx, per_step)[1], ref.batch(starts[idx], per_step)[1])   # episode 0's rows


def test_padded_context_tokens_are_masked_out():
    from onis.skills.u_onis import CausalTransformer

    torch.manual_seed(0)
    net = CausalTransformer(5, 6, n_ctx=3, H=4, d_model=16, n_heads=4, n_layers=2, out_dim=7).eval()
    ctx = torch.randn(2, 3, 5)
    ctx[:, 2] = 0.0                       # one clause slot of padding
    S = torch.randn(2, 4, 6)
    with torch.no_grad():
        ref = net(ctx, S)
        net.pos[2] += 10.0                # whatever the padded slot holds does not reach the output ...
        torch.testing.assert_close(net(ctx, S), ref)
        net.pos[1] += torch.randn(16)       # ... a real clause does
        assert not torch.allclose(net(ctx, S), ref)


# --------------------------------------------------------------------------- decoder
def test_decoder_bce_falls():
    g = np.random.default_rng(0)
    N, S, D = 1000, 6, 4
    states = torch.from_numpy(g.normal(size=(N, S)).astype(np.float32))
    t0 = torch.from_numpy(g.integers(0, N, N))
    z = torch.from_numpy(g.normal(size=(N, D)).astype(np.float32))
    y = ((states - states[t0]).norm(dim=1) > 3.2).long()
    torch.manual_seed(0)
    dec = SkillDecoder(S, D, hidden=32, n_layers=4)
    curves = train_decoder(dec, states, t0, z, y, batch=128, steps=200, lr=5e-3, seed=0, desc="test")
    first, last = _first_last(curves["loss"], 10)
    assert last < first - 0.1, (first, last)
    with torch.no_grad():
        assert ((dec(states[t0], states, z) > 0).long() == y).float().mean() > 0.8


def test_same_seed_same_numbers():
    """A stage's torch setup (setup_torch) seeds everything a model's initialisation draws: the
    same seed gives the same losses, another seed other losses (red when setup_torch's seed is
    randomised or ignored)."""
    eps, texts = _toy_episodes()
    threads = torch.get_num_threads()

    def run(seed):
        setup_torch(1, seed)
        model = _toy_model(seed=None)
        return train_u(model, TrainData(eps, H=5), texts, batch=32, steps=10, lr=1e-3, alpha=1.0, seed=1,
                       desc="det", negatives=1)["loss"]

    try:
        runs = [run(123), run(123), run(124)]
    finally:
        torch.use_deterministic_algorithms(False)
        torch.set_num_threads(threads)
    assert runs[0] == runs[1]
    assert runs[0] != runs[2]
