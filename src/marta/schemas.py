"""Declared schemas (JSON Schema, draft 2020-12) of every file a user can hand to marta.

`validate` checks a parsed file against its schema with the `jsonschema` library and turns
the first violation into one `MartaInputError` line naming the file, the field and what is
allowed. The loaders (`gait`, `experiments.load_gains_file`, `config.TrainConfig.from_dict`,
`runs`) call it before they build anything, so a bad file never gets half-way.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import jsonschema
from jsonschema.exceptions import ValidationError

from marta import robot
from marta.control.balance import GAIN_BOUNDS
from marta.control.tfs import GENES
from marta.errors import MartaInputError
from marta.fitness import FITNESS
from marta.sim.simulator import TOE_MODES

_NUMBER = {"type": "number"}
_NONNEG_INT = {"type": "integer", "minimum": 0}
_GAIN = {"type": "number", "minimum": 0, "exclusiveMaximum": 1e4}
_PID = {"type": "array", "items": _GAIN, "minItems": 3, "maxItems": 3}

GENOME: dict[str, Any] = {
    "type": "object",
    "properties": {
        g.name: {"type": "number", "minimum": g.lower, "maximum": g.upper} for g in GENES
    },
    "required": [g.name for g in GENES],
    "additionalProperties": False,
}

GAINS: dict[str, Any] = {
    "oneOf": [
        {
            "type": "object",
            "properties": {
                "gains": {
                    "type": "object",
                    "properties": {j: _PID for j in robot.WAIST_JOINTS},
                    "additionalProperties": False,
                    "minProperties": 1,
                }
            },
            "required": ["gains"],
        },
        {
            "type": "object",
            "properties": {
                "joint": {"enum": list(robot.WAIST_JOINTS)},
                "kp": _GAIN,
                "ki": _GAIN,
                "kd": _GAIN,
            },
            "required": ["joint", "kp", "ki", "kd"],
            "not": {"required": ["gains"]},
        },
    ]
}

_RANGE = {"type": "array", "items": _NUMBER, "minItems": 2, "maxItems": 2}
EXPERIMENT: dict[str, Any] = {
    "type": "object",
    "properties": {
        "name": {"type": "string"},
        "description": {"type": "string"},
        "controller": {
            "type": "object",
            "properties": {
                "waist": {
                    "type": "object",
                    "properties": {
                        "modes": {
                            "type": "object",
                            "properties": {
                                j: {"enum": ["fixed", "P", "PID"]} for j in robot.WAIST_JOINTS
                            },
                            "additionalProperties": False,
                        },
                        "gains": {
                            "type": "object",
                            "properties": {j: _PID for j in robot.WAIST_JOINTS},
                            "additionalProperties": False,
                        },
                    },
                    "required": ["modes", "gains"],
                },
                "ankle": {"type": "object"},
                "ramp_cycles": {"type": "integer", "minimum": 1, "maximum": 100},
                "posture_blend_s": {"type": "number", "minimum": 0, "maximum": 10},
            },
            "required": ["waist", "ankle", "ramp_cycles", "posture_blend_s"],
        },
        "fitness": {"type": "string"},
        "seconds": {"type": "number", "exclusiveMinimum": 0, "maximum": 3600},
        "trials": {"type": "integer", "minimum": 1, "maximum": 1000},
        "perturbation": {
            "type": "object",
            "properties": {
                "joint_noise_rad": _NUMBER,
                "friction_range": _RANGE,
                "servo_gain_range": _RANGE,
                "imu_noise_deg": _NUMBER,
                "stratified": {"type": "boolean"},
            },
        },
        "thesis": {"type": "string"},
        "toe": {"enum": list(TOE_MODES)},
        "learn": {
            "type": "array",
            "items": {"enum": [*GAIN_BOUNDS, "waist_pitch_kp"]},
            "uniqueItems": True,
        },
    },
    "required": [
        "name",
        "description",
        "controller",
        "fitness",
        "seconds",
        "trials",
        "perturbation",
    ],  # fmt: skip
}

GAIT: dict[str, Any] = {
    "type": "object",
    "properties": {
        "format": {"const": "marta-gait/2"},
        "genome": GENOME,
        "experiment": EXPERIMENT,
        "fitness_name": {"enum": list(FITNESS)},
    },
    "required": ["format", "genome", "experiment"],
}

CONFIG: dict[str, Any] = {
    "type": "object",
    "properties": {
        "experiment": EXPERIMENT,
        "optimizer": {"enum": ["ga", "cma", "map-elites"]},
        "fitness": {"enum": list(FITNESS)},
        "population": {"type": "integer", "minimum": 2, "maximum": 100_000},
        "generations": {"type": "integer", "minimum": 1, "maximum": 100_000},
        "trials": {"type": "integer", "minimum": 1, "maximum": 1000},
        "seconds": {"type": "number", "minimum": 0.01, "maximum": 3600},
        "seed": {"type": "integer", "minimum": 0, "exclusiveMaximum": 2**63},
        "optimizer_options": {"type": "object"},
        "gains_file": {"type": ["string", "null"]},
    },
    "required": [
        "experiment",
        "fitness",
        "population",
        "generations",
        "trials",
        "seconds",
        "seed",
    ],  # fmt: skip
}

#: The counters of checkpoint.json (the optimizer's own state is checked by the optimizer).
CHECKPOINT: dict[str, Any] = {
    "type": "object",
    "properties": {
        "format": {"const": "marta-checkpoint/1"},
        "config_hash": {"type": "string"},
        "generation": {"type": "integer", "minimum": -1},
        "next_genome_id": _NONNEG_INT,
        "sim_seconds": {"type": "number", "minimum": 0},
        "wall_seconds": {"type": "number", "minimum": 0},
        "history_rows": _NONNEG_INT,
        "evaluation_rows": _NONNEG_INT,
        "best": {
            "oneOf": [
                {"type": "null"},
                {
                    "type": "object",
                    "properties": {"genome": GENOME, "fitness": _NUMBER},
                    "required": ["genome", "fitness"],
                },
            ]
        },
        "optimizer": {"type": "object"},
    },
    "required": [
        "format",
        "config_hash",
        "next_genome_id",
        "sim_seconds",
        "wall_seconds",
        "history_rows",
        "evaluation_rows",
        "best",
        "optimizer",
    ],  # fmt: skip
}


_PID_TERMS = ("kp", "ki", "kd")


def _where(err: ValidationError) -> str:
    parts = list(err.absolute_path)
    # [kp, ki, kd] triples: name the term, not its index.
    if len(parts) >= 2 and parts[-2] in robot.WAIST_JOINTS and isinstance(parts[-1], int):
        if 0 <= parts[-1] < 3:
            parts[-1] = _PID_TERMS[parts[-1]]
    return ".".join(str(p) for p in parts) or "(top level)"


def _what(err: ValidationError) -> str:
    s = err.schema if isinstance(err.schema, Mapping) else {}
    v = err.validator
    if v in ("minimum", "maximum", "exclusiveMinimum", "exclusiveMaximum"):
        lo = s.get("minimum", s.get("exclusiveMinimum"))
        hi = s.get("maximum", s.get("exclusiveMaximum"))
        if hi is None:
            return f"= {err.instance!r} must be >= {lo}"
        if lo is None:
            return f"= {err.instance!r} must be <= {hi}"
        return f"= {err.instance!r} is outside [{lo}, {hi}]"
    if v == "type":
        return f"= {_short(err.instance)} must be of type {err.validator_value}"
    if v == "required":
        missing = [k for k in err.validator_value if k not in (err.instance or {})]
        return f"misses field(s) {', '.join(map(repr, missing))}"
    if v == "additionalProperties":
        allowed = list(s.get("properties", {}))
        extra = [k for k in err.instance if k not in allowed]
        return f"has unknown field(s) {', '.join(map(repr, extra))}; allowed: " + ", ".join(allowed)
    if v in ("enum", "const"):
        allowed = err.validator_value if v == "enum" else [err.validator_value]
        return f"= {_short(err.instance)}; allowed: {', '.join(map(str, allowed))}"
    return err.message if len(err.message) < 160 else err.message[:157] + "..."


def _short(x: Any) -> str:
    r = repr(x)
    return r if len(r) <= 40 else r[:37] + "..."


def validate(instance: Any, schema: Mapping[str, Any], what: str) -> None:
    """Check `instance` against `schema`.

    Args:
        instance: The parsed file.
        schema: One of this module's schemas.
        what: The file (or its kind) for the message, e.g. ``"gains file g.json"``.

    Raises:
        MartaInputError: one line: what, the field's path, and what is allowed.
    """
    cls = jsonschema.validators.validator_for(schema)
    errors = list(cls(schema).iter_errors(instance))
    if not errors:
        return
    err = jsonschema.exceptions.best_match(errors)
    if err.validator == "oneOf" and err.context:
        err = jsonschema.exceptions.best_match(err.context)
    raise MartaInputError(f"{what}: {_where(err)} {_what(err)}")


def read_json(path: Path, what: str) -> Any:
    """Parse a user's JSON file (json only: never unpickled or evaluated).

    Raises:
        MartaInputError: missing, unreadable, or not JSON (one line naming the file).
    """
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise MartaInputError(f"{what}: file not found: {path}") from None
    except IsADirectoryError:
        raise MartaInputError(f"{what}: {path} is a directory, not a file") from None
    except (OSError, UnicodeDecodeError) as e:
        raise MartaInputError(f"{what}: cannot read {path}: {e}") from None
    try:
        return json.loads(text)
    except (ValueError, RecursionError) as e:
        msg = str(e).splitlines()[0][:120] if str(e) else type(e).__name__
        raise MartaInputError(f"{what}: {path} is not valid JSON ({msg})") from None
