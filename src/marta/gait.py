"""Self-describing gait files: a genome together with the experiment it was learned with.

A gait file (a run's ``best.json``, the shipped ``data/best_gait.json``, any export) holds

* ``format``: `GAIT_FORMAT`;
* ``genome``: the nine TFS genes (thesis Table 6);
* ``experiment``: the full resolved experiment (`Experiment.to_dict`): waist modes and
  gains, ankle strategy, ramp, perturbation ranges; its ``name`` is only a label;
* ``fitness_name``: the fitness it was learned with;
* anything else (trials, provenance, validation), kept as it is in `Gait.meta`.

Replaying a gait (`marta walk`, `marta report`, the Python API) uses the file's experiment,
never the registry's current entry of the same name. Older files still load (`load_gait`
migrates them on read): a plain gene object walks with EXP-05; a ``best.json`` from before
the format field takes the experiment of the ``config.json`` beside it, or else the
registry's entry of its name with the gains it recorded.
"""

from __future__ import annotations

import json
import os
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from marta.atomic import atomic_write_json
from marta.control.tfs import genome_from_dict, genome_to_dict
from marta.errors import MartaInputError
from marta.experiments import Experiment, experiment_from_dict, get_experiment
from marta.schemas import GAIT, read_json, validate

GAIT_FORMAT = "marta-gait/2"
SHIPPED_GAIT = Path(__file__).resolve().parent / "data" / "best_gait.json"
#: Gaits shipped with the package, by name (`load_gait("balance")`, `--genome balance`).
#: The default (`shipped`, also `robust-n`) passes the "Balance while walking" bar; `robust`
#: is the flat-floor gait that was the default before it (RESULTS §8, §14).
SHIPPED_GAITS: dict[str, Path] = {
    "shipped": SHIPPED_GAIT,
    "robust-n": SHIPPED_GAIT,
    "robust": SHIPPED_GAIT.parent / "robust_gait.json",
    "balance": SHIPPED_GAIT.parent / "balance_gait.json",
    "robust-d": SHIPPED_GAIT.parent / "robust_d_gait.json",
    "from-scratch": SHIPPED_GAIT.parent / "from_scratch_gait.json",
    "robust-l": SHIPPED_GAIT.parent / "robust_l_gait.json",
    "robust-m": SHIPPED_GAIT.parent / "robust_m_gait.json",
}
#: The experiment a bare genome (no experiment recorded) walks with.
DEFAULT_EXPERIMENT = "EXP-05"
#: Keys of a gait file that `Gait` holds itself (the rest is `meta`).
_OWN_KEYS = ("format", "genome", "experiment", "fitness_name", "gains", "controller")


@dataclass(frozen=True, eq=False)
class Gait:
    """A genome and everything needed to replay it.

    Attributes:
        genome: The nine TFS parameters in `tfs.GENE_NAMES` order ([s] or [rad]).
        experiment: The controller and perturbations it was learned with.
        fitness_name: The fitness it was learned with (FF1..FF8).
        source: The file it was read from, if any.
        meta: The file's other fields (trials, provenance, validation...), as read.
        migrated: How an old file was interpreted, if it was ("" for a current file).
    """

    genome: np.ndarray
    experiment: Experiment
    fitness_name: str = "FF4"
    source: str | None = None
    meta: Mapping[str, Any] = field(default_factory=dict)
    migrated: str = ""

    @property
    def label(self) -> str:
        """The experiment's registry name (a label, not a lookup key)."""
        return self.experiment.name

    def with_experiment(self, experiment: Experiment) -> Gait:
        """The same genome under another experiment (an explicit override)."""
        return replace(self, experiment=experiment)

    def to_dict(self) -> dict[str, Any]:
        """The file's JSON form (current format)."""
        return {
            "format": GAIT_FORMAT,
            "genome": genome_to_dict(self.genome),
            "experiment": self.experiment.to_dict(),
            "fitness_name": self.fitness_name,
            **{k: v for k, v in self.meta.items() if k not in _OWN_KEYS},
        }


def gait_from_dict(
    d: Any, source: str | None = None, run_config: Mapping[str, Any] | None = None
) -> Gait:
    """Interpret a gait file's content (any format version).

    Args:
        d: The parsed JSON.
        source: Where it came from (for messages).
        run_config: The ``config.json`` beside an old ``best.json``, if there is one.

    Raises:
        MartaInputError: not a gait, a bad genome (the gene is named), or a bad experiment.
    """
    where = f"gait {source}: " if source else "gait: "
    if not isinstance(d, Mapping):
        raise MartaInputError(f"{where}expected a JSON object")
    if "genome" not in d:  # a bare gene object
        return Gait(
            genome_from_dict(d),
            get_experiment(DEFAULT_EXPERIMENT),
            source=source,
            migrated=f"bare genome: walked with {DEFAULT_EXPERIMENT}",
        )
    genome = genome_from_dict(d["genome"])
    meta = {k: v for k, v in d.items() if k not in _OWN_KEYS}
    fitness = d.get("fitness_name", "FF4")
    if not isinstance(fitness, str):
        raise MartaInputError(f"{where}fitness_name must be a string, got {fitness!r}")
    fmt = d.get("format")
    exp_field = d.get("experiment")
    if fmt is not None:
        if fmt != GAIT_FORMAT:
            raise MartaInputError(f"{where}format {fmt!r} is not {GAIT_FORMAT!r}")
        validate(d, GAIT, where.rstrip(": "))
        assert isinstance(exp_field, Mapping)
        return Gait(genome, _experiment(exp_field, where), fitness, source, meta)
    # Format 1: "experiment" was the registry name.
    name = exp_field if isinstance(exp_field, str) else DEFAULT_EXPERIMENT
    cfg_exp = (run_config or {}).get("experiment")
    if isinstance(cfg_exp, Mapping) and cfg_exp.get("name") == name:
        exp = _experiment(cfg_exp, where)
        how = "format 1: experiment from the run's config.json"
    else:
        exp = get_experiment(name)
        how = f"format 1: registry entry {name}"
        ctrl = d.get("controller")
        if isinstance(ctrl, Mapping):
            exp = _experiment({**exp.to_dict(), "controller": ctrl}, where)
            how += " with the file's controller"
        elif isinstance(d.get("gains"), Mapping):
            try:
                gains = {k: _pid_triple(v) for k, v in d["gains"].items()}
            except (TypeError, ValueError):
                raise MartaInputError(f"{where}gains must map joints to [kp, ki, kd]") from None
            exp = exp.with_gains(gains)
            how += " with the file's gains"
    return Gait(genome, exp, fitness, source, meta, migrated=how)


def _pid_triple(v: Any) -> tuple[float, float, float]:
    kp, ki, kd = (float(x) for x in v)
    return kp, ki, kd


def _experiment(d: Mapping[str, Any], where: str) -> Experiment:
    try:
        return experiment_from_dict(d)
    except MartaInputError as e:
        raise MartaInputError(f"{where}{e}") from None
    except (KeyError, TypeError, ValueError, AttributeError) as e:
        raise MartaInputError(f"{where}bad experiment ({type(e).__name__}: {e})") from None


def load_gait(path: str | os.PathLike[str] | None = None) -> Gait:
    """Read a gait file (default: the shipped gait).

    Args:
        path: A gait file, a run's ``best.json``, a run directory, a bare genome JSON, or
            the name of a shipped gait (`SHIPPED_GAITS`) when no such file exists.

    Raises:
        MartaInputError: the file is missing or not a gait (one line naming it).
    """
    p = SHIPPED_GAIT if path is None else Path(path)
    if isinstance(path, str) and path in SHIPPED_GAITS and not p.exists():
        p = SHIPPED_GAITS[path]
    if p.is_dir():
        p = p / "best.json"
    d = read_json(p, "gait")
    run_config = None
    cfg_file = p.parent / "config.json"
    if isinstance(d, Mapping) and "format" not in d and cfg_file.is_file():
        try:
            run_config = json.loads(cfg_file.read_text())
        except (OSError, ValueError):
            run_config = None
    return gait_from_dict(d, str(p), run_config if isinstance(run_config, Mapping) else None)


def save_gait(gait: Gait, path: str | os.PathLike[str]) -> Path:
    """Write a gait file atomically (current format)."""
    return atomic_write_json(Path(path), gait.to_dict())
