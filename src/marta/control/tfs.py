"""The TFS gait genome and the Truncated-Fourier-Series trajectory generator (thesis §5.1.1).

Everything here is written in the thesis's own variables and sign convention (eq. 96–106 and
108–109, before any mapping onto model joints; that mapping lives in the decoupled
controller). The genome is Table 6 of the thesis, nine genes in this order:

* ``T`` — period of one full gait cycle (two steps) [s]; sets walking speed.
* ``D_plus`` — D+, amplitude of the shoulder pitch swing, eq. 104 [rad]. The thesis's negative
  amplitude D− is taken equal to D+, as the thesis itself does for the pelvis.
* ``A_plvP`` — amplitude of the pelvis (hip) pitch sine, eq. 96–97 [rad].
* ``O_plvP`` — offset of the pelvis (hip) pitch, eq. 96–97 [rad].
* ``A_plvR`` — amplitude of the pelvis (hip) roll sine, eq. 102–103 [rad].
* ``t2_plvR`` — t_2p, time delay of the pelvis (hip) roll sine, eq. 102–103 [s].
* ``C_knP`` — amplitude of the knee pitch half-sine, eq. 98–99 [rad].
* ``O_knP`` — offset of the knee pitch, eq. 98–99 [rad] (bent knee < 0).
* ``t2_knP`` — t_2k, time delay of the knee pitch sine, eq. 98–99 [s].

Regions and floating point. Eq. 100–101 split every cycle k into R1 = [kT, T/2 + kT) and
R2 = [T/2 + kT, (k+1)T), decided by the *unshifted* time t. Both the region and the cycle
index of the damping factor (§6.4.4) come from one number, ``u = t/T + PHASE_EPS``:
``k = floor(u)``, ``phase = u − k`` and t is in R1 iff ``phase < 0.5``. The tiny epsilon
(1e-9 of a cycle) makes a control tick that lands on a boundary in exact arithmetic — e.g.
t = 0.8 = 2T for T = 0.4, where t/T may come out as 1.9999999999999998 — fall on the side the
half-open intervals say it belongs to (the later one), consistently for d_f and the region.
It moves the boundaries 1e-9·T earlier, far below the 10 ms control period.

Damping factor (§6.4.4): ``d_f(t) = min(max(floor(u), 0), n) / n`` with n = ``ramp_cycles``
(default 4): 0 during the first cycle, then 0.25, 0.5, 0.75 and 1.0 from the fifth cycle on.
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TextIO

import numpy as np

from marta.errors import MartaInputError

__all__ = [
    "ANGLE_INDEX",
    "ANGLE_NAMES",
    "DEFAULT_RAMP_CYCLES",
    "GENES",
    "GENE_NAMES",
    "LOWER",
    "PHASE_EPS",
    "TRAJECTORY_COLUMNS",
    "UPPER",
    "Gene",
    "TFSGenerator",
    "as_genome",
    "damping_factor",
    "genome_from_dict",
    "genome_to_dict",
    "load_genome",
    "thesis_angles",
    "trajectory_table",
    "write_trajectory_csv",
]


@dataclass(frozen=True)
class Gene:
    """One gene of the TFS genome (Table 6).

    Attributes:
        name: Gene name as used in genome files, e.g. ``"A_plvP"``.
        lower: Smallest allowed value [unit].
        upper: Largest allowed value [unit].
        unit: ``"s"`` or ``"rad"``.
    """

    name: str
    lower: float
    upper: float
    unit: str


GENES: tuple[Gene, ...] = (
    Gene("T", 0.1, 2.0, "s"),
    Gene("D_plus", -0.7, 0.7, "rad"),
    Gene("A_plvP", -0.7, 0.7, "rad"),
    Gene("O_plvP", -0.7, 0.7, "rad"),
    Gene("A_plvR", -0.7, 0.7, "rad"),
    Gene("t2_plvR", -1.0, 1.0, "s"),
    Gene("C_knP", -1.0, 1.0, "rad"),
    Gene("O_knP", -1.0, 0.026, "rad"),
    Gene("t2_knP", -1.0, 1.0, "s"),
)
GENE_NAMES: tuple[str, ...] = tuple(g.name for g in GENES)
LOWER: np.ndarray = np.array([g.lower for g in GENES], dtype=np.float64)
UPPER: np.ndarray = np.array([g.upper for g in GENES], dtype=np.float64)
# Shared module constants: make accidental in-place edits fail loudly instead of silently
# changing the bounds for every optimizer in the process.
LOWER.setflags(write=False)
UPPER.setflags(write=False)
_GENE_INDEX = {name: i for i, name in enumerate(GENE_NAMES)}

#: Output names of the generator, in the order `TFSGenerator.angles` writes them.
ANGLE_NAMES: tuple[str, ...] = (
    "d_f",
    "RplvP",
    "LplvP",
    "RknP",
    "LknP",
    "RplvR",
    "LplvR",
    "shP",
    "RankP",
    "LankP",
    "RankR",
    "LankR",
)
ANGLE_INDEX: dict[str, int] = {name: i for i, name in enumerate(ANGLE_NAMES)}
#: Columns of `trajectory_table` / the ``marta trajectory --csv`` output.
TRAJECTORY_COLUMNS: tuple[str, ...] = ("t", *ANGLE_NAMES)

#: Fraction of a cycle added to t/T before taking floor / phase (see module docstring).
PHASE_EPS = 1e-9
#: Cycles over which the damping factor ramps from 0 to 1 (§6.4.4: "4 cycles").
DEFAULT_RAMP_CYCLES = 4
#: Refuse trajectory tables larger than this (rows); 1e6 rows = 10^4 s at 100 Hz, ~100 MB.
MAX_TRAJECTORY_ROWS = 1_000_000

GenomeLike = np.ndarray | Sequence[float] | Mapping[str, float]


# --------------------------------------------------------------------------------------------
# Genome validation and I/O
# --------------------------------------------------------------------------------------------


def _fmt_range(gene: Gene) -> str:
    # repr() of the Python float prints 2.0 as "2.0" and 0.026 as "0.026": the Table 6 values.
    return f"[{float(gene.lower)!r}, {float(gene.upper)!r}] {gene.unit}"


def _check_gene(gene: Gene, value: object) -> float:
    """Return ``value`` as a float after checking type, finiteness and bounds."""
    # bool is an int subclass; "T": true in a JSON file is a mistake, not 1.0 s.
    if isinstance(value, bool) or not isinstance(value, int | float | np.integer | np.floating):
        raise MartaInputError(f"genome: {gene.name} = {value!r} is not a number")
    x = float(value)
    if not math.isfinite(x):
        raise MartaInputError(f"genome: {gene.name} = {x!r} is not a finite number")
    if not gene.lower <= x <= gene.upper:
        raise MartaInputError(f"genome: {gene.name} = {x!r} is outside {_fmt_range(gene)}")
    return x


def genome_from_dict(d: Mapping[str, object]) -> np.ndarray:
    """Validate a gene-name → value mapping and return the genome vector.

    Args:
        d: Exactly the nine genes of `GENES` (any order), each a finite number within its
            Table 6 bounds ([s] for T, t2_plvR, t2_knP; [rad] for the others).

    Returns:
        Float64 array of shape (9,), in `GENE_NAMES` order.

    Raises:
        MartaInputError: One line naming the offending gene and its allowed range, e.g.
            ``genome: T = 5.0 is outside [0.1, 2.0] s``.
    """
    if not isinstance(d, Mapping):
        raise MartaInputError(
            f"genome: expected a JSON object with the genes {', '.join(GENE_NAMES)}, "
            f"got {type(d).__name__}"
        )
    unknown = [k for k in d if k not in _GENE_INDEX]
    if unknown:
        raise MartaInputError(
            f"genome: unknown gene(s) {', '.join(repr(k) for k in unknown)} "
            f"(allowed: {', '.join(GENE_NAMES)})"
        )
    missing = [name for name in GENE_NAMES if name not in d]
    if missing:
        raise MartaInputError(
            f"genome: missing gene(s) {', '.join(missing)} (all nine are required: "
            f"{', '.join(GENE_NAMES)})"
        )
    return np.array([_check_gene(g, d[g.name]) for g in GENES], dtype=np.float64)


def genome_to_dict(g: GenomeLike) -> dict[str, float]:
    """Return the genome as ``{gene name: value}`` in `GENE_NAMES` order (JSON-ready floats).

    Args:
        g: Genome vector of shape (9,) (or a mapping, which is validated and re-ordered).

    Raises:
        MartaInputError: If ``g`` does not have nine values.
    """
    if isinstance(g, Mapping):
        g = genome_from_dict(g)
    arr = np.asarray(g, dtype=np.float64)
    if arr.shape != (len(GENES),):
        raise MartaInputError(f"genome: expected {len(GENES)} genes, got shape {arr.shape}")
    return {name: float(v) for name, v in zip(GENE_NAMES, arr, strict=True)}


def as_genome(g: GenomeLike) -> np.ndarray:
    """Validate any genome form (vector or mapping) and return a fresh float64 (9,) array.

    Raises:
        MartaInputError: Wrong length, a non-finite value or a value outside its bounds.
    """
    if isinstance(g, Mapping):
        return genome_from_dict(g)
    try:
        arr = np.array(g, dtype=np.float64)
    except (TypeError, ValueError):
        raise MartaInputError("genome: expected nine numbers") from None
    if arr.shape != (len(GENES),):
        raise MartaInputError(f"genome: expected {len(GENES)} genes, got shape {arr.shape}")
    for gene, x in zip(GENES, arr, strict=True):
        _check_gene(gene, float(x))
    return arr


def load_genome(path: str | os.PathLike[str]) -> np.ndarray:
    """Read a genome JSON file: a plain gene object, or best.json's ``{"genome": {...}, ...}``.

    The file is parsed with `json` only (never unpickled or evaluated).

    Args:
        path: File to read (UTF-8 JSON).

    Returns:
        Float64 array of shape (9,), in `GENE_NAMES` order.

    Raises:
        MartaInputError: Missing/unreadable file, invalid JSON, or an invalid genome; the
            one-line message names the file.
    """
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise MartaInputError(f"genome: file not found: {p}") from None
    except (OSError, UnicodeDecodeError) as exc:
        reason = exc.strerror if isinstance(exc, OSError) and exc.strerror else str(exc)
        raise MartaInputError(f"genome: cannot read {p}: {reason}") from None
    try:
        data = json.loads(text)
    except json.JSONDecodeError as exc:
        raise MartaInputError(
            f"genome: {p} is not valid JSON (line {exc.lineno}, column {exc.colno}: {exc.msg})"
        ) from None
    if isinstance(data, dict) and isinstance(data.get("genome"), dict):
        data = data["genome"]
    try:
        return genome_from_dict(data)
    except MartaInputError as exc:
        raise MartaInputError(f"{exc} (in {p})") from None


# --------------------------------------------------------------------------------------------
# The equations
# --------------------------------------------------------------------------------------------


def _check_ramp(ramp_cycles: int) -> int:
    if isinstance(ramp_cycles, bool) or not isinstance(ramp_cycles, int | np.integer):
        raise MartaInputError(f"ramp_cycles = {ramp_cycles!r} must be a whole number >= 0")
    if ramp_cycles < 0:
        raise MartaInputError(f"ramp_cycles = {ramp_cycles!r} must be >= 0")
    return int(ramp_cycles)


def damping_factor(
    t: float | np.ndarray, T: float, ramp_cycles: int = DEFAULT_RAMP_CYCLES
) -> float | np.ndarray:
    """Damping factor d_f of §6.4.4: 0 in cycle 0, rising by 1/ramp_cycles per cycle to 1.

    Args:
        t: Time since the gait started [s] (scalar or array).
        T: Gait period [s], > 0.
        ramp_cycles: Cycles of ramp; 0 disables damping (d_f = 1 throughout).

    Returns:
        d_f in [0, 1], a float for scalar ``t``, else an array of ``t``'s shape.
    """
    n = _check_ramp(ramp_cycles)
    if n == 0:
        return 1.0 if np.ndim(t) == 0 else np.ones(np.shape(t))
    k = np.floor(np.asarray(t, dtype=np.float64) / T + PHASE_EPS)
    df = np.clip(k, 0.0, n) / n
    return float(df) if df.ndim == 0 else df


def thesis_angles(
    t: float | np.ndarray, genome: GenomeLike, ramp_cycles: int = DEFAULT_RAMP_CYCLES
) -> dict[str, np.ndarray]:
    """Evaluate eq. 96–106 and 108–109 at the times ``t`` (vectorised).

    Args:
        t: Time(s) since the gait started [s], any shape.
        genome: The nine genes (vector in `GENE_NAMES` order or mapping); validated.
        ramp_cycles: Damping-factor ramp length in cycles (§6.4.4).

    Returns:
        ``{name: array of t's shape}`` for every name in `ANGLE_NAMES`: ``d_f`` [-] and the
        thesis angles [rad], in the thesis sign convention.
    """
    T, D_plus, A_plvP, O_plvP, A_plvR, t2_plvR, C_knP, O_knP, t2_knP = (
        float(x) for x in as_genome(genome)
    )
    n = _check_ramp(ramp_cycles)
    t = np.asarray(t, dtype=np.float64)
    w = 2.0 * math.pi / T

    u = t / T + PHASE_EPS
    k = np.floor(u)
    in_r1 = (u - k) < 0.5  # eq. 100; everything else is R2 (eq. 101)
    df = np.clip(k, 0.0, n) / n if n else np.ones_like(t)

    s = np.sin(w * t)
    plv_p = df * A_plvP * s
    rplvp = O_plvP + plv_p  # eq. 96
    lplvp = O_plvP - plv_p  # eq. 97
    kn = df * C_knP * np.sin(w * (t - t2_knP))
    rknp = np.where(in_r1, O_knP, O_knP - kn)  # eq. 98: the right knee moves in R2
    lknp = np.where(in_r1, O_knP + kn, O_knP)  # eq. 99: the left knee moves in R1
    rplvr = df * (A_plvR * np.sin(w * (t - t2_plvR)))  # eq. 102
    lplvr = rplvr.copy()  # eq. 103: both hips roll to the same side
    # Eq. 104 has a positive (D+) and a negative (D−) shoulder amplitude; Table 6 evolves
    # only D+, so D− = D+. Kept as two names so the mapping stays visible.
    D_minus = D_plus
    shp = df * np.where(in_r1, D_plus, D_minus) * s  # eq. 104
    return {
        "d_f": df,
        "RplvP": rplvp,
        "LplvP": lplvp,
        "RknP": rknp,
        "LknP": lknp,
        "RplvR": rplvr,
        "LplvR": lplvr,
        "shP": shp,
        "RankP": -(rplvp + rknp),  # eq. 105
        "LankP": -(lplvp + lknp),  # eq. 106
        "RankR": -rplvr,  # eq. 108
        "LankR": -lplvr,  # eq. 109
    }


class TFSGenerator:
    """Scalar, allocation-free TFS evaluation for the 100 Hz control loop.

    Gives the same numbers as `thesis_angles` (to floating-point rounding) but with plain
    Python floats and `math.sin`, writing into a caller-owned buffer.

    Args:
        genome: The nine genes (vector in `GENE_NAMES` order or mapping); validated.
        ramp_cycles: Damping-factor ramp length in cycles (§6.4.4), default 4.

    Example:
        >>> gen = TFSGenerator(genome)
        >>> buf = np.empty(len(ANGLE_NAMES))
        >>> gen.angles(0.37, buf)[ANGLE_INDEX["RknP"]]
    """

    __slots__ = (
        "genome",
        "ramp_cycles",
        "_T",
        "_w",
        "_inv_T",
        "_inv_n",
        "_D_plus",
        "_D_minus",
        "_A_plvP",
        "_O_plvP",
        "_A_plvR",
        "_t2_plvR",
        "_C_knP",
        "_O_knP",
        "_t2_knP",
    )

    def __init__(self, genome: GenomeLike, ramp_cycles: int = DEFAULT_RAMP_CYCLES) -> None:
        g = as_genome(genome)
        g.setflags(write=False)
        self.genome: np.ndarray = g
        self.ramp_cycles: int = _check_ramp(ramp_cycles)
        (
            self._T,
            self._D_plus,
            self._A_plvP,
            self._O_plvP,
            self._A_plvR,
            self._t2_plvR,
            self._C_knP,
            self._O_knP,
            self._t2_knP,
        ) = (float(x) for x in g)
        self._D_minus = self._D_plus  # D− = D+, see thesis_angles
        self._w = 2.0 * math.pi / self._T
        self._inv_T = 1.0 / self._T
        self._inv_n = 1.0 / self.ramp_cycles if self.ramp_cycles else 0.0

    @property
    def period(self) -> float:
        """Gait period T [s]."""
        return self._T

    def angles(self, t: float, out: np.ndarray | None = None) -> np.ndarray:
        """Write d_f and the eleven thesis angles at time ``t`` into ``out``.

        Args:
            t: Time since the gait started [s].
            out: Float buffer of at least 12 entries, filled in `ANGLE_NAMES` order
                (d_f [-], then angles [rad]). Allocated only when omitted.

        Returns:
            ``out``.
        """
        if out is None:
            out = np.empty(len(ANGLE_NAMES), dtype=np.float64)
        t = float(t)
        # Same u as thesis_angles (t/T, not t*(1/T)) so both paths agree on boundary ticks.
        u = t / self._T + PHASE_EPS
        k = math.floor(u)
        in_r1 = (u - k) < 0.5
        if self.ramp_cycles:
            df = (0 if k < 0 else (k if k < self.ramp_cycles else self.ramp_cycles)) * self._inv_n
        else:
            df = 1.0
        w = self._w
        s = math.sin(w * t)
        plv_p = df * self._A_plvP * s
        rplvp = self._O_plvP + plv_p
        lplvp = self._O_plvP - plv_p
        kn = df * self._C_knP * math.sin(w * (t - self._t2_knP))
        o_kn = self._O_knP
        if in_r1:
            rknp = o_kn
            lknp = o_kn + kn
            shp = df * self._D_plus * s
        else:
            rknp = o_kn - kn
            lknp = o_kn
            shp = df * self._D_minus * s
        plvr = df * (self._A_plvR * math.sin(w * (t - self._t2_plvR)))
        # One slice assignment instead of twelve numpy item writes (~1 µs less per step).
        out[:12] = (
            df,
            rplvp,
            lplvp,
            rknp,
            lknp,
            plvr,
            plvr,
            shp,
            -(rplvp + rknp),
            -(lplvp + lknp),
            -plvr,
            -plvr,
        )
        return out


# --------------------------------------------------------------------------------------------
# Trajectory table / CSV (`marta trajectory --csv`)
# --------------------------------------------------------------------------------------------


def _n_rows(seconds: float, ctrl_dt: float) -> int:
    for name, v in (("seconds", seconds), ("ctrl_dt", ctrl_dt)):
        if isinstance(v, bool) or not isinstance(v, int | float | np.integer | np.floating):
            raise MartaInputError(f"{name} = {v!r} is not a number")
    if not (math.isfinite(seconds) and seconds >= 0.0):
        raise MartaInputError(f"seconds = {seconds!r} must be a finite number >= 0")
    if not (math.isfinite(ctrl_dt) and ctrl_dt > 0.0):
        raise MartaInputError(f"ctrl_dt = {ctrl_dt!r} must be a finite number > 0")
    n = int(round(seconds / ctrl_dt))
    if n > MAX_TRAJECTORY_ROWS:
        raise MartaInputError(
            f"seconds = {seconds!r} gives {n} rows at ctrl_dt = {ctrl_dt!r}; "
            f"at most {MAX_TRAJECTORY_ROWS} are allowed"
        )
    return n


def trajectory_table(
    genome: GenomeLike,
    seconds: float,
    ctrl_dt: float = 0.01,
    ramp_cycles: int = DEFAULT_RAMP_CYCLES,
) -> tuple[list[str], np.ndarray]:
    """Open-loop TFS outputs at every control tick, as ``marta trajectory --csv`` prints them.

    Rows are the ticks the control loop evaluates: t_k = k·ctrl_dt for
    k = 0 … n−1 with n = round(seconds / ctrl_dt), i.e. t = 0 included and t = seconds
    excluded (a 35 s episode at 100 Hz has 3500 control steps, the last at 34.99 s). t is
    computed as k·ctrl_dt, never by accumulation, so tick times carry no drift.

    Args:
        genome: The nine genes (vector or mapping); validated.
        seconds: Duration [s], >= 0.
        ctrl_dt: Control period [s], > 0 (DESIGN default 0.01 s).
        ramp_cycles: Damping-factor ramp length in cycles (§6.4.4).

    Returns:
        ``(header, table)``: header is `TRAJECTORY_COLUMNS` as a list; table has shape
        (n, 13), column 0 = t [s], then d_f and the angles [rad].

    Raises:
        MartaInputError: Invalid genome, seconds or ctrl_dt, or too many rows.
    """
    n = _n_rows(float(seconds), float(ctrl_dt))
    t = np.arange(n, dtype=np.float64) * float(ctrl_dt)
    angles = thesis_angles(t, genome, ramp_cycles)
    table = np.empty((n, len(TRAJECTORY_COLUMNS)), dtype=np.float64)
    table[:, 0] = t
    for j, name in enumerate(ANGLE_NAMES, start=1):
        table[:, j] = angles[name]
    return list(TRAJECTORY_COLUMNS), table


def write_trajectory_csv(
    genome: GenomeLike,
    seconds: float,
    file: str | os.PathLike[str] | TextIO,
    ctrl_dt: float = 0.01,
    ramp_cycles: int = DEFAULT_RAMP_CYCLES,
) -> int:
    """Write `trajectory_table` as CSV (header line, then one line per control tick).

    Numbers are printed with ``%.12g``: 12 significant digits keep every value within
    ~1e-12 relative of the computed double (ample for 1e-6 comparisons) while tick times
    such as 57·0.01 print as ``0.57`` rather than ``0.5700000000000001``. Negative zero is
    printed as ``0``.

    Args:
        genome: The nine genes (vector or mapping); validated.
        seconds: Duration [s].
        file: A path, or an open text stream (e.g. ``sys.stdout``), which is not closed.
        ctrl_dt: Control period [s].
        ramp_cycles: Damping-factor ramp length in cycles (§6.4.4).

    Returns:
        Number of data rows written.
    """
    header, table = trajectory_table(genome, seconds, ctrl_dt, ramp_cycles)
    table = table + 0.0  # -0.0 + 0.0 == +0.0: no "-0" cells in the output
    lines = [",".join(header)]
    lines.extend(",".join(format(v, ".12g") for v in row) for row in table.tolist())
    text = "\n".join(lines) + "\n"
    if hasattr(file, "write"):
        file.write(text)  # type: ignore[union-attr]
    else:
        from marta.atomic import atomic_write_text

        atomic_write_text(file, text)  # type: ignore[arg-type]
    return len(table)
