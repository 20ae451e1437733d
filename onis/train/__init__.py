"""Training, written once for every trainer (skills, dynamics, baselines): the loop
(:func:`fit`), EMA and rollout selection (:class:`Selection`), loss curves to MLflow
(:func:`log_curves`) and atomic checkpoints (:func:`save_checkpoint`)."""
from .checkpoint import save_checkpoint
from .loop import fit, log_curves
from .selection import Selection, WeightAverage, ema_update

__all__ = ["fit", "log_curves", "save_checkpoint", "Selection", "WeightAverage", "ema_update"]
