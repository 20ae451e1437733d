"""A trained OnIS agent (S-OnIS or U-OnIS), loaded from the pipeline's artifacts, that
turns one demonstration into a :class:`BatchPolicy` (used by ``onis evaluate`` and
``onis imitate``).

Artifacts: ``transfer_<enc>.pt`` (psi_enc, pi_tr), for S-OnIS ``s_onis.pt`` (z_L) and
``decoder_s_onis.pt`` (Phi_dec), for U-OnIS ``u_onis.pt``, and ``backbone.json`` where a
text or a video has to be embedded (U-OnIS instructions; ``onis imitate`` videos).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Callable

import numpy as np
import torch

from onis.clip.text import TextEmbedder
from onis.constants import ENCODERS, TASK_SETS, scene_of
from onis.utils.device import current as current_device
from onis.utils.errors import ModelNotTrained, need

if TYPE_CHECKING:  # pragma: no cover
    from onis import params

from .harness import EpisodeSpec
from .onis_policy import OnISPolicy, TrueSkillPolicy, UOnISPolicy

__all__ = ["DemoContext", "ModelNotTrained", "OnISAgent", "TextEmbedder", "eval_demo_source"]


@dataclass
class DemoContext:
    """One demonstration: an instruction, or a video as frame embeddings."""

    modality: str
    instruction: str | None = None
    frame_emb: np.ndarray | None = None
    frame_index: np.ndarray | None = None
    steps: int | None = None
    key: tuple | None = None   # identifies a recorded demonstration (skill sequences are cached by it)


class OnISAgent:
    """An OnIS agent from its trained files; ``evaluation`` and ``skills`` are the typed params
    sections it reads (``evaluation.decoder_threshold``, ``.decoder_hold``, ``.min_skill_steps``;
    ``skills.s_onis.sequence``, ``.switch_penalty``)."""

    def __init__(self, encoder: str, transfer: str, *, evaluation: "params.Evaluation", skills: "params.Skills",
                 s_onis: str | None = None, decoder: str | None = None, u_onis: str | None = None,
                 backbone: str | None = None, scene: str = "standard"):
        from onis.dynamics.train import load_model

        if encoder not in ENCODERS:
            raise ValueError(f"unknown encoder {encoder!r} (allowed: {list(ENCODERS)})")
        self.encoder = encoder
        self.tasks = tuple(TASK_SETS[scene].tasks.values())   # the scene's orders (U-OnIS's candidate instructions)
        self.transfer = load_model(torch.load(need(transfer, "skill transfer model"), map_location=current_device(),
                                              weights_only=False))
        self.text_embedding = TextEmbedder(backbone)
        self.threshold, self.min_steps = evaluation.decoder_threshold, evaluation.min_skill_steps
        self.hold = evaluation.decoder_hold
        self.sequence, self.switch_penalty = skills.s_onis.sequence, skills.s_onis.switch_penalty
        if encoder == "s_onis":
            from onis.skills import decoder as decmod
            from onis.skills.s_onis import SOnIS

            self.enc = SOnIS.load(need(s_onis, "S-OnIS encoder"))
            self.dec, _ = decmod.load(need(decoder, "S-OnIS skill decoder"))
            self.H = self.enc.H
        else:
            from onis.skills import u_onis as umod

            self.model, self.ck = umod.load(need(u_onis, "U-OnIS encoder"))
            self.H = self.model.H
            self.dec = None   # Phi_dec, loaded by policy() where the codes are held (the ceiling needs none)
            self._held, self._decoder_path = (evaluation.u_onis_codes or "online") == "held", decoder
            self.text_embedding = TextEmbedder(backbone, umod.instruction_texts(self.ck))
            self._candidates = None

    @classmethod
    def from_inputs(cls, cfg, encoder: str, inputs) -> "OnISAgent":
        return cls(encoder, transfer=(inputs.transfer or {}).get(encoder), evaluation=cfg.evaluation, skills=cfg.skills,
                   s_onis=inputs.s_onis, decoder=(inputs.decoders or {}).get(encoder), u_onis=inputs.u_onis,
                   backbone=inputs.backbone, scene=scene_of(cfg))

    @property
    def backbone(self):
        return self.text_embedding.backbone

    def s_onis_text_encoder(self):
        """S-OnIS's Phi_L(.; theta_p) on the pipeline's backbone (built on first use)."""
        if getattr(self, "_s_text", None) is None:
            self._s_text = self.enc.text_encoder(self.backbone)
        return self._s_text

    def candidate_texts(self) -> np.ndarray:
        """U-OnIS video: the instruction set L = the instructions of every task prefix."""
        from onis.data.instructions import episode_instruction

        if self._candidates is None:
            instr = sorted({episode_instruction(t[:k]) for t in self.tasks for k in range(1, len(t) + 1)})
            self._candidates = np.stack([self.model.context(s, self.text_embedding) for s in instr])
        return self._candidates

    # ---------------------------------------------------------------- Phi_enc of one demonstration
    def skill_sequence(self, demo: DemoContext) -> list[int]:
        """S-OnIS: the skill sequence of a demonstration (indices into z_L)."""
        from onis.clip.embed import clip_window_embeddings
        from onis.skills.windows import collapse

        if demo.modality == "language":
            return self.enc.encode_language(demo.instruction, self.s_onis_text_encoder())
        if demo.frame_emb is None or len(demo.frame_emb) == 0:
            raise ValueError("empty video demonstration")
        phi = clip_window_embeddings(demo.frame_emb, demo.frame_index, int(demo.steps), self.H)
        return collapse(self.enc.encode_video(phi, self.sequence, self.switch_penalty))

    def u_context(self, demo: DemoContext) -> tuple:
        from onis.clip.embed import video_tokens

        if demo.modality == "language":
            return ("language", self.model.context(demo.instruction, self.text_embedding))
        return ("video", (video_tokens(demo.frame_emb, int(self.model.n_video_tokens)), self.candidate_texts()))

    def demo_skills(self, demo: DemoContext) -> list[int]:
        """:meth:`skill_sequence`, cached per recorded demonstration / instruction (a video
        without a ``key`` -- e.g. a user's file -- is encoded every time)."""
        if demo.key is None and demo.modality == "video":
            return self.skill_sequence(demo)
        if getattr(self, "_skills_cache", None) is None:
            self._skills_cache = {}
        key = (demo.modality, demo.instruction, demo.key)
        if key not in self._skills_cache:
            self._skills_cache[key] = self.skill_sequence(demo)
        return self._skills_cache[key]

    def policy(self, demo_of: Callable[[EpisodeSpec], DemoContext]):
        if self.encoder == "s_onis":
            return OnISPolicy(self.transfer, self.dec, self.enc.z_L, lambda sp: self.demo_skills(demo_of(sp)), self.threshold, self.min_steps,
                              self.hold)
        if self._held and self.dec is None:
            from onis.skills import decoder as decmod

            self.dec, _ = decmod.load(need(self._decoder_path, "U-OnIS skill decoder (evaluation.u_onis_codes: held)"))
        return UOnISPolicy(self.transfer, self.model, lambda sp: self.u_context(demo_of(sp)), self.dec, self.threshold,
                           self.min_steps, self.hold)

    def ceiling_policy(self, subtask_codes: dict[str, int] | None = None) -> TrueSkillPolicy:
        """pi_tr with the true current subtask's skill at every step (the ceiling).  S-OnIS:
        the subtask's semantic skill z_L; U-OnIS: its code in ``subtask_codes`` (the majority
        code of the subtask's steps in the train labels, :func:`onis.skills.evaluate.subtask_codes`)."""
        if self.encoder == "s_onis":
            return TrueSkillPolicy(self.transfer, self.enc.z_L, {n: i for i, n in enumerate(self.enc.skill_names)})
        if not subtask_codes:
            raise ValueError("U-OnIS's ceiling needs the subtask -> code map of its train labels")
        return TrueSkillPolicy(self.transfer, self.model.vq.codebook.weight.detach().cpu().numpy(), subtask_codes)

    def describe_skill(self, idx: int) -> str:
        if self.encoder == "s_onis":
            return self.enc.skill_names[int(idx)]
        return f"code {int(idx)}"


def eval_demo_source(demos, modality: str, instruction_variant: str = "none",
                     rewrite: Callable[[str], str] | None = None) -> Callable[[EpisodeSpec], DemoContext]:
    """The demonstration of each evaluation episode (onis.evaluate.demos); language:
    the episode's instruction, rephrased by ``instruction_variant`` (table:novellanguage), then
    ``rewrite`` (params ``word_knowledge``: :func:`onis.clip.word_knowledge.instruction_rewriter`)."""
    from .demos import instruction

    def of(sp: EpisodeSpec) -> DemoContext:
        if modality == "language":
            text = instruction(sp.subtasks, instruction_variant)
            return DemoContext("language", instruction=rewrite(text) if rewrite else text)
        v = demos.video(sp.task_id, sp.K, sp.episode)
        return DemoContext("video", frame_emb=v.frame_emb, frame_index=v.frame_index, steps=v.steps,
                           key=(v.key, v.K))

    return of
