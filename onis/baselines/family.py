"""The interface of a baseline family (BC-Z, DT, SPiRL, ...): one class per family, one
instance in :data:`onis.baselines.registry.FAMILIES`.

A family owns its params section ``baselines.<name>`` (``onis.params``; ``batch_size``,
``steps`` and ``lr`` are read by the training stage) and says how to

* ``build(cfg, ts, spec)``: the model from its params and the train set (``spec``: the
  registry entry, :class:`onis.baselines.registry.Baseline`, says what it is conditioned on);
* ``step_fn(model, ts, spec, data, draw, seed)``: one training step ``i -> (loss, parts)`` on
  batches of windows of ``data`` (:class:`onis.baselines.common.Steps`, ``pad = window(model)``
  steps on each side of a step; ``draw()`` gives a batch of its rows);
* act: ``policy_cls`` (a :class:`onis.baselines.common.BaselinePolicy`).

Training (:meth:`BaselineFamily.train`: the train data's state normalisation, the one loop
:func:`onis.train.fit` with the stage's EMA and rollout selection) and checkpoints
(:meth:`load`; the model's constructor arguments are its ``arch``) are the same for every
family.
"""
from __future__ import annotations

import abc
from typing import Callable, ClassVar

import torch

from onis.train import fit

from . import common

OPTIMISER_KEYS = ("weight_decay", "warmup_steps", "grad_clip", "precision")   # fit()'s options a params section may set


class BaselineFamily(abc.ABC):
    name: ClassVar[str]         # params section baselines.<name>; the checkpoint's kind
    model_cls: ClassVar[type]   # the model (a common.StateNorm)
    policy_cls: ClassVar[type]  # its batch policy (a common.BaselinePolicy)

    def params(self, cfg):
        """The family's params section ``baselines.<name>``."""
        return getattr(cfg.baselines, self.name)

    @abc.abstractmethod
    def build(self, cfg, ts: common.TrainSet, spec) -> torch.nn.Module:
        """The untrained model."""

    @abc.abstractmethod
    def window(self, model) -> int:
        """Steps of context on each side of a training step (``common.Steps``' padding)."""

    @abc.abstractmethod
    def step_fn(self, model, ts: common.TrainSet, spec, data: common.Steps, draw: Callable[[], torch.Tensor],
                seed: int) -> Callable[[int], tuple]:
        """``i -> (loss, {name: float})`` for :func:`onis.train.fit`."""

    def train(self, model, ts: common.TrainSet, spec, batch: int, steps: int, lr: float, seed: int,
              select=None, optimiser: dict | None = None, context_norm: bool = False) -> dict:
        """Adam on the model's parameters for ``steps`` steps (``optimiser``: :func:`onis.train.fit`'s
        ``weight_decay`` / ``warmup_steps`` / ``grad_clip``, see :meth:`optimiser`); the loss curves.
        ``context_norm`` (``baselines.context_norm``): a model that concatenates its conditioning to
        the state standardises it by the train contexts (:meth:`common.StateNorm.set_ctx_norm`)."""
        mean, std = ts.state_stats()
        model.set_norm(mean, std)
        if context_norm and hasattr(model, "ctx_mean"):
            model.set_ctx_norm(ts.context(spec.train_modality))
        data = common.Steps(ts, self.window(model), mean, std)
        step = self.step_fn(model, ts, spec, data, data.sampler(batch, seed), seed)
        model.train()
        curves = fit([(model.parameters(), lr)], step, steps, spec.name, select=select, **(optimiser or {}))
        model.eval()
        return curves

    def optimiser(self, cfg) -> dict:
        """The optimiser options the family's params section sets (``weight_decay``, ``warmup_steps``,
        ``grad_clip``, ``precision``; absent: plain Adam in float32)."""
        p = self.params(cfg)
        return {k: getattr(p, k) for k in OPTIMISER_KEYS if getattr(p, k, None) is not None}

    def load(self, path: str):
        """``(model, checkpoint)`` of a checkpoint of this family."""
        return common.load_checkpoint(path, self.name, self.model_cls)

    def policy(self, model, modality: str, demo_of, text_embed=None):
        return self.policy_cls(model, modality, demo_of, text_embed)
