"""Local controllers taken over from an earlier MDGPS run (a warm start).

The paper's code trained its accelerometer (limited-observation) policy from the local
controllers of an earlier run: they act on the 96-D state, not on the observation, so a
full-observation run's controllers serve a limited-observation run of the same conditions and
segments as they are.  :func:`load_controllers` reads them from a saved model or a run folder;
:func:`check_controllers` makes sure they fit the run that takes them over.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

from sb3_mdgps.local import LinearGaussianPolicy

Controllers = list[list[LinearGaussianPolicy]]


#: Saves in a run folder that are not its final model: the best evaluation's and checkpoints.
_NOT_FINAL = ("best_model.zip", "rl_model_")


def _model_file(source: Path) -> Path:
    """The saved model of ``source``: the file itself, or a run folder's one final model (the
    top-level ``.zip`` that is neither ``best_model.zip`` nor a ``rl_model_*`` checkpoint)."""
    if source.is_file():
        return source
    if not source.is_dir():
        raise ValueError(f"init_controllers {str(source)!r} is neither a saved model nor a folder")
    finals = sorted(p for p in source.glob("*.zip") if not p.name.startswith(_NOT_FINAL))
    if len(finals) != 1:
        found = [p.name for p in finals] or "none"
        raise ValueError(f"init_controllers folder {str(source)!r} must hold exactly one final "
                         f"model (a *.zip besides best_model.zip and checkpoints), found {found}")
    return finals[0]


def load_controllers(source: Any, algo: type) -> Controllers:
    """The local controllers, ``[condition][segment]``, of ``source``: a model of ``algo``
    (the MDGPS class, which passes itself: the algorithm builds on this module, not the other
    way round), a path to a saved one or a run folder holding one, or the nested list
    itself."""
    if isinstance(source, algo):
        return source.controllers
    if isinstance(source, (str, os.PathLike)):
        return algo.load(_model_file(Path(source)), device="cpu").controllers
    if isinstance(source, list) and all(isinstance(row, list) for row in source):
        return source
    raise ValueError("init_controllers must be an MDGPS model, a path to a saved one or a run "
                     f"folder, or a [condition][segment] list, got {type(source).__name__}")


def check_controllers(controllers: Controllers, C: int, L: int, T: int, dX: int, dU: int
                      ) -> Controllers:
    """``controllers`` if they are C conditions x L segments of (T, dX, dU) controllers."""
    if len(controllers) != C or any(len(row) != L for row in controllers):
        shape = [len(row) for row in controllers]
        raise ValueError(f"init_controllers hold {len(controllers)} conditions with {shape} "
                         f"segments; this run has {C} conditions of {L} segments")
    for c, row in enumerate(controllers):
        for seg, ctrl in enumerate(row):
            if not isinstance(ctrl, LinearGaussianPolicy):
                raise ValueError(f"init_controllers[{c}][{seg}] is a {type(ctrl).__name__}, "
                                 "not a LinearGaussianPolicy")
            if (ctrl.T, ctrl.dX, ctrl.dU) != (T, dX, dU):
                raise ValueError(f"init_controllers[{c}][{seg}] has (T, dX, dU) = "
                                 f"{(ctrl.T, ctrl.dX, ctrl.dU)}; this run needs {(T, dX, dU)}")
    return [list(row) for row in controllers]
