"""Skill-sequence decoding, the U-OnIS deployment policy, evaluation specs from params,
the Tables 1/2 rendering, and `onis imitate`'s input checks."""
from __future__ import annotations

import json

import numpy as np
import pytest
import torch

from onis.skills.windows import collapse
from onis.skills.sequence import decode, segment


def _noisy_scores(seq, run=40, noise=0.6, S=4, seed=0):
    rng = np.random.default_rng(seed)
    gt = np.repeat(seq, run)
    sc = rng.normal(0, noise, (len(gt), S))
    sc[np.arange(len(gt)), gt] += 1.0
    return sc, gt


def test_segment_recovers_a_noisy_ordered_sequence_where_argmax_flickers():
    sc, gt = _noisy_scores([2, 0, 3, 1])
    arg = decode(sc, "argmax", 0.0)
    assert len(collapse(arg)) > 10                       # the per-step argmax flickers
    z = segment(sc, penalty=2.0, unique=True)
    assert collapse(z) == [2, 0, 3, 1]
    assert (z == gt).mean() > 0.95


def test_segment_unique_never_revisits_a_skill_and_sticky_may():
    sc = np.zeros((30, 3))
    sc[:10, 0] = sc[10:20, 1] = sc[20:, 0] = 1.0          # 0, 1, 0: a revisit
    assert collapse(segment(sc, 0.1, unique=False)) == [0, 1, 0]
    u = collapse(segment(sc, 0.1, unique=True))
    assert len(u) == len(set(u))


def test_zero_penalty_sticky_is_the_argmax_and_bad_args_refused():
    sc, _ = _noisy_scores([0, 1], run=20)
    assert (segment(sc, 0.0, unique=False) == sc.argmax(1)).all()
    with pytest.raises(ValueError, match="penalty"):
        segment(sc, -1.0)
    with pytest.raises(ValueError, match="allowed"):
        decode(sc, "viterbi", 1.0)


def test_bad_sequence_param_refused():
    from onis.config import ConfigError, resolve, read_params

    raw = read_params("params.yaml")
    raw["skills"]["s_onis"]["sequence"] = "smooth"
    with pytest.raises(ConfigError, match=r"skills.s_onis.sequence.*segment"):
        resolve(raw)
    raw = read_params("params.yaml")
    raw["dynamics_encoder"]["pair_strategy"] = "nearby"
    with pytest.raises(ConfigError, match=r"dynamics_encoder.pair_strategy.*episode"):
        resolve(raw)
    raw = read_params("params.yaml")
    raw["dynamics_encoder"]["vq"] = "yes"
    with pytest.raises(ConfigError, match=r"dynamics_encoder.vq.*true or false"):
        resolve(raw)


def test_eval_specs_cover_tasks_k_levels_and_spread_cells_over_tasks():
    from onis.config import load_config
    from onis.envs import EVAL_TASK_IDS
    from onis.evaluate.stage import specs_from_config

    cfg = load_config("params.yaml", profile="paper")
    specs = specs_from_config(cfg)
    cells = {}
    for s in specs:
        cells.setdefault((s.K, s.level), set()).add((s.task_id, s.episode))
    assert set(cells) == {(K, lv) for K in (1, 2, 4) for lv in ("stationary", "low", "medium", "high")}
    assert all(len(v) == 48 for v in cells.values())      # 6 per task x 8 tasks
    assert {s.task_id for s in specs} == set(EVAL_TASK_IDS)
    assert specs == specs_from_config(cfg)                 # deterministic


def test_demo_cut_at_the_end_of_subtask_k():
    from onis.evaluate.demos import steps_until_done

    ids = np.array([0] * 5 + [1] * 3 + [2] * 4)
    assert steps_until_done(ids, 1) == 5 and steps_until_done(ids, 2) == 8 and steps_until_done(ids, 3) == 12


class _FakeUOnIS(torch.nn.Module):
    """theta_l / theta_v stand-ins: the code is 1 once the hand x of the last state > 0."""

    H = 2
    n_video_tokens = 2

    def __init__(self):
        super().__init__()
        from onis.nn import VectorQuantizer

        self.vq = VectorQuantizer(3, 2)

    def norm_states(self, s):
        return s

    def z_l(self, text, W):
        idx = (W[:, -1, 0] > 0).long()
        return type("O", (), {"indices": idx})()

    def candidates(self, texts, W):
        B, M = W.shape[0], texts.shape[-2]
        codes = torch.arange(M)[None].expand(B, M) % 3
        return codes, self.vq.codebook(codes)

    def z_v(self, video, W):
        return self.vq.codebook.weight[:1].expand(W.shape[0], -1)


def test_u_onis_policy_infers_the_skill_online_from_recent_states():
    from conftest import transfer_config
    from onis.dynamics.train import train_transfer
    from onis.envs import EVAL_TASK_IDS
    from onis.evaluate.harness import episode_specs, run_cell
    from onis.evaluate.onis_policy import UOnISPolicy
    from tests.test_dynamics import _episodes

    torch.set_num_threads(1)
    eps = [type(e)(np.pad(e.states, ((0, 0), (0, 140 - e.states.shape[1]))), e.actions,
                   np.zeros((len(e.states), 2), np.float32)) for e in _episodes()]
    model = train_transfer(eps, transfer_config(steps=3, batch_size=16), progress=False)
    fake = _FakeUOnIS()
    pol = UOnISPolicy(model, fake, lambda sp: ("language", np.zeros(3, np.float32)))
    specs = episode_specs(task_ids=EVAL_TASK_IDS[:1], Ks=(1,), levels=("stationary",), episodes=2)
    res = run_cell(pol, specs, env_kwargs={"max_steps": 12})
    assert [r.steps for r in res] == [12, 12]
    for tr in pol.trace:
        assert len(tr) == 12 and all(t["skill"] in (0, 1) for t in tr)
        # a code of the book where psi_enc quantizes h, -1 where h is continuous (dynamics_encoder.vq: false)
        assert all((t["dynamics_code"] >= 0) == model.config.dynamics_encoder.vq for t in tr)
    # video context: argmax over the candidate texts' codes
    pol_v = UOnISPolicy(model, fake, lambda sp: ("video", (np.zeros((2, 3), np.float32), np.zeros((4, 3), np.float32))))
    run_cell(pol_v, specs[:1], env_kwargs={"max_steps": 5})
    assert len(pol_v.trace[0]) == 5


class _XDecoder:
    """Phi_dec stand-in: "done" once the hand x of the current state > 0.5."""

    def prob(self, s0, s, z):
        return (s[:, 0] > 0.5).float()


def _stub_transfer():
    from types import SimpleNamespace

    de = SimpleNamespace(subtraj_len=3, input_dims=4)
    return SimpleNamespace(encoder=torch.nn.Identity(), policy=torch.nn.Identity(), decoder=torch.nn.Identity(),
                           config=SimpleNamespace(dynamics_encoder=de))


def test_u_onis_held_code_is_kept_until_the_decoder_ends_its_skill():
    """evaluation.u_onis_codes: held -- theta's code flickers, the held one does not; once Phi_dec has
    fired (hold steps, after min_steps), the next code theta gives that differs from the ended one is held."""
    from onis.evaluate.onis_policy import UOnISPolicy

    pol = UOnISPolicy(_stub_transfer(), _FakeUOnIS(), lambda sp: ("language", np.zeros(3, np.float32)),
                      decoder=_XDecoder(), threshold=0.5, min_steps=2, hold=2)
    pol.reset([None], [None])
    rows = np.array([0])
    xs = [-1, 0.2, -1, 0.3, -1, 0.8, 0.9, 0.9, -1, 0.3]
    #  theta: 0    1   0    1   0    1    1    1   0    1   (code 1 where x > 0)
    got = []
    for x in xs:
        s = np.zeros((1, 140), np.float32)
        s[0, 0] = x
        got.append(int(pol._skills(rows, s, [{}])[1][0]))
    # held 0 through the flicker; Phi_dec above 0.5 from x = 0.8 on fires at its 2nd step (x = 0.9): the
    # next code differing from 0 (theta's 1, at once) is held through theta's later 0
    assert got == [0, 0, 0, 0, 0, 0, 1, 1, 1, 1]
    # without a decoder: theta's code at every step (the paper's Algorithm 2 as written)
    online = UOnISPolicy(_stub_transfer(), _FakeUOnIS(), lambda sp: ("language", np.zeros(3, np.float32)))
    online.reset([None], [None])
    out = []
    for x in xs:
        s = np.zeros((1, 140), np.float32)
        s[0, 0] = x
        out.append(int(online._skills(rows, s, [{}])[1][0]))
    assert out == [int(x > 0) for x in xs]


def test_u_onis_horizon_codes_are_taken_every_h_steps():
    """skills.u_onis.hold: horizon -- the code is inferred at every H-th step (H = 2 here) and kept between."""
    from onis.evaluate.onis_policy import UOnISPolicy

    model = _FakeUOnIS()
    model.hold = "horizon"
    pol = UOnISPolicy(_stub_transfer(), model, lambda sp: ("language", np.zeros(3, np.float32)))
    pol.reset([None], [None])
    got = []
    for x in [-1, 1, 1, -1, -1, 1, 1]:
        s = np.zeros((1, 140), np.float32)
        s[0, 0] = x
        got.append(int(pol._skills(np.array([0]), s, [{"stage": 0}])[1][0]))
    assert got == [0, 0, 1, 1, 0, 0, 1]   # theta's codes at steps 0, 2, 4, 6


def test_oneshot_table_cells_show_ours_interval_and_paper(tmp_path):
    from onis.report.oneshot import load_results, oneshot_table

    p = tmp_path / "onis_s_onis_video.json"
    eps = [{"K": 1, "level": "stationary", "score": float(i < 7), "success": i < 7, "steps": 10} for i in range(8)]
    stale = [{"K": 1, "level": "stationary", "episodes": 8, "score": 0.5, "ci_low": 0.4, "ci_high": 0.6}]
    p.write_text(json.dumps({"method": "S-OnIS", "modality": "video", "episodes": eps, "summary": stale}))
    t = oneshot_table(load_results([str(p)]), "video")
    assert "| K | non-st. | V-SPiRL | BC-Z | U-OnIS | S-OnIS |" in t
    row = next(line for line in t.splitlines() if line.startswith("| 1 | stationary |"))
    assert row.endswith("| 87.5 [47, 100] (100.0) |")      # from the episodes (7 of 8: exact), not the summary
    assert "– (61.5)" in row                                  # a baseline without artifact: paper only


def test_imitate_refuses_bad_inputs(tmp_path):
    from onis.config import load_config
    from onis.data.instructions import UnknownInstructionError
    from onis.evaluate.agent import ModelNotTrained, OnISAgent
    from onis.evaluate.imitate import BadInput, imitate, read_video

    cfg = load_config("params.yaml", profile="tiny")
    with pytest.raises(ModelNotTrained, match="train it first"):
        OnISAgent("s_onis", str(tmp_path / "missing.pt"), evaluation=cfg.evaluation, skills=cfg.skills)
    bad = tmp_path / "demo.mp4"
    bad.write_bytes(b"not a video")
    with pytest.raises(BadInput, match="could not be read"):
        read_video(str(bad))
    (tmp_path / "x.txt").write_text("x")
    with pytest.raises(BadInput, match="unsupported"):
        read_video(str(tmp_path / "x.txt"))
    with pytest.raises(BadInput, match="does not exist"):
        read_video(str(tmp_path / "none.mp4"))
    with pytest.raises(UnknownInstructionError):
        imitate(cfg, object(), instruction="juggle the teapot", out=str(tmp_path / "o.mp4"))


def test_deployed_subtrajectory_matches_training():
    """The actor's tau_t from its running history == subtrajectories() of training."""
    from onis.dynamics.sampling import subtrajectories
    from conftest import transfer_config
    from onis.dynamics.train import train_transfer
    from onis.evaluate.onis_policy import TransferActor
    from tests.test_dynamics import _episodes

    torch.set_num_threads(1)
    eps = [type(e)(np.pad(e.states, ((0, 0), (0, 140 - e.states.shape[1]))), e.actions, e.skills)
           for e in _episodes()]
    model = train_transfer(eps, transfer_config(steps=2, batch_size=8), progress=False)
    act = TransferActor(model)
    act._reset_history(1)
    S = eps[0].states[:6].astype(np.float32)
    A = eps[0].actions[:6].astype(np.float32)
    P = model.norm(S)[:, :4].astype(np.float32)
    for t in range(6):
        tau = act._taus(np.array([0]), S[[t]])
        np.testing.assert_allclose(tau[0], subtrajectories(P, A, np.array([t]), 3)[0], rtol=1e-5, atol=1e-5)
        act._record(np.array([0]), S[[t]], A[[t]])
