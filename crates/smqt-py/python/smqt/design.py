"""Design optimisation from Python: :func:`optimize` is ``smqt design --optimize``.

A design file (TOML; every key in ``docs/DESIGN_OPTIMISATION.md``) names a base model, the box
of attachment points, the joint-axis tilts and cone half-angles to search, the constraints and
the objective: the guaranteed tip force min_k α_k / w_k, the largest external tip load held at
hover within every cone and thrust bound, in every direction of a set (sphere, hemisphere or
weighted task directions). Each α_k is a convex SOCP solved with clarabel; the outer search is
CMA-ES (or particle swarm), seeded and reproducible.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any, Dict, Mapping, Optional, Union

from . import _native
from .sweep import toml_dumps

__all__ = ["optimize"]

DesignLike = Union[str, "os.PathLike[str]", Mapping[str, Any]]


def optimize(
    design: DesignLike,
    output: Optional[Union[str, "os.PathLike[str]"]] = None,
) -> Dict[str, Any]:
    """Optimise a design; the result is the object ``smqt design --optimize --json`` prints.

    Parameters
    ----------
    design
        A design file's path, TOML text (a string holding a newline), or a dict with the design
        file's keys (``{"model": {...}, "attachment": {...}, "objective": {...}, ...}``).
    output
        Also write the best design here as a scenario file (what ``-o best.toml`` writes: a hover
        that ``smqt check`` and ``smqt run`` accept).

    Returns
    -------
    dict
        ``quadrotors``, ``algorithm``, ``seed``, ``variables``, ``evaluations``,
        ``generations``, ``directions`` (world NED, unit), ``weights``, ``min_separation`` (m),
        ``before`` and ``after`` (each: ``attachments`` [{r (m), p, phi_deg}], ``guaranteed``
        (N, None if infeasible), ``per_direction`` (N), ``binding`` (index), ``binds``,
        ``separation`` (m), ``closure``, ``infeasible``), ``active_bounds`` and ``model`` (the
        best design as a scenario ``[model]`` table).

    Raises
    ------
    ConfigError
        A bad design file, with the CLI's message: ``FILE:LINE:COL: key: reason``, the source
        line and a hint (a dict's or a text's file is ``<design>``).
    SimulationError
        The search failed.
    """
    if isinstance(design, Mapping):
        raw, scenario = _native.design_optimize("<design>", toml_dumps(design))
    elif isinstance(design, str) and "\n" in design:
        raw, scenario = _native.design_optimize("<design>", design)
    elif isinstance(design, (str, os.PathLike)):
        raw, scenario = _native.design_optimize(os.fspath(design))
    else:
        raise TypeError(
            f"design: expected a path, TOML text or a dict, got {type(design).__name__}"
        )
    if output is not None:
        Path(os.fspath(output)).write_text(scenario, encoding="utf-8")
    return json.loads(raw)
