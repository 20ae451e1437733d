"""A shifted visual domain for rendering (the stand-in of the paper's real-world videos,
``tbl: realworld_noisy_finetune``): only what the camera sees changes, never the physics.

* the camera: moved by ``camera_offset`` (metres, world frame) and turned by ``camera_tilt``
  degrees about its own horizontal axis (``cam_pos``, ``cam_quat``);
* the lights: every light's diffuse, ambient and specular colour and the headlight's times
  ``light_scale``;
* the colours: every geom's and material's RGB with its hue rotated by ``hue_shift`` (a
  fraction of the circle) and its saturation times ``saturation_scale`` (HSV, matplotlib's
  conversion); alpha unchanged.

Every field touched is a visual one (``cam_*``, ``light_*`` colours, ``vis.headlight``,
``geom_rgba``, ``mat_rgba``), so stepping a shifted model gives the same states as the
unshifted one (``tests/test_domain_shift.py`` replays recorded episodes and checks it).
"""
from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any, Mapping

import numpy as np

__all__ = ["VisualShift", "apply_visual_shift"]


@dataclass(frozen=True)
class VisualShift:
    camera_offset: tuple[float, float, float] = (0.0, 0.0, 0.0)
    camera_tilt: float = 0.0
    light_scale: float = 1.0
    hue_shift: float = 0.0
    saturation_scale: float = 1.0

    @classmethod
    def from_cfg(cls, sec: Any) -> "VisualShift | None":
        """The ``domain_shift`` params section as a shift (``None`` where ``kind`` is none)."""
        if sec is None or str(sec.kind) == "none":
            return None
        return cls(tuple(float(x) for x in sec.camera_offset), float(sec.camera_tilt), float(sec.light_scale),
                   float(sec.hue_shift), float(sec.saturation_scale))

    def as_dict(self) -> dict:
        return asdict(self)


def _recolour(rgba: np.ndarray, hue_shift: float, saturation_scale: float) -> np.ndarray:
    from matplotlib.colors import hsv_to_rgb, rgb_to_hsv

    out = np.array(rgba, dtype=np.float64, copy=True)
    if len(out) == 0:
        return out.astype(np.float32)
    hsv = rgb_to_hsv(np.clip(out[:, :3], 0.0, 1.0))
    hsv[:, 0] = np.mod(hsv[:, 0] + hue_shift, 1.0)
    hsv[:, 1] = np.clip(hsv[:, 1] * saturation_scale, 0.0, 1.0)
    out[:, :3] = hsv_to_rgb(hsv)
    return out.astype(np.float32)


def _tilt(quat: np.ndarray, degrees: float) -> np.ndarray:
    """The camera frame ``quat`` (w, x, y, z) turned about its own x axis (image horizontal)."""
    import mujoco

    half = np.deg2rad(degrees) / 2.0
    q_local = np.array([np.cos(half), np.sin(half), 0.0, 0.0])
    out = np.zeros(4)
    mujoco.mju_mulQuat(out, np.asarray(quat, np.float64), q_local)
    return out


def apply_visual_shift(model, camera: str, shift: "VisualShift | Mapping | None"):
    """Shift ``model``'s visual domain in place for rendering from ``camera``; returns it."""
    if shift is None:
        return model
    if isinstance(shift, Mapping):
        shift = VisualShift(**shift)
    cid = model.camera(camera).id
    model.cam_pos[cid] = model.cam_pos[cid] + np.asarray(shift.camera_offset, np.float64)
    if shift.camera_tilt:
        model.cam_quat[cid] = _tilt(model.cam_quat[cid], shift.camera_tilt)
    s = float(shift.light_scale)
    for field in ("light_diffuse", "light_ambient", "light_specular"):
        setattr(model, field, np.clip(getattr(model, field) * s, 0.0, 1.0))
    hl = model.vis.headlight
    hl.ambient[:] = np.clip(np.asarray(hl.ambient) * s, 0.0, 1.0)
    hl.diffuse[:] = np.clip(np.asarray(hl.diffuse) * s, 0.0, 1.0)
    hl.specular[:] = np.clip(np.asarray(hl.specular) * s, 0.0, 1.0)
    if shift.hue_shift or shift.saturation_scale != 1.0:
        model.geom_rgba[:] = _recolour(model.geom_rgba, shift.hue_shift, shift.saturation_scale)
        model.mat_rgba[:] = _recolour(model.mat_rgba, shift.hue_shift, shift.saturation_scale)
    return model
