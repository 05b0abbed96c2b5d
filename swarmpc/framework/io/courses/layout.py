"""Building blocks shared by the generators: parameter checks, lattices, leader, rules.

Used by the random obstacle fields of :mod:`swarmpc.framework.io.generator` and by the course
families of :mod:`swarmpc.framework.io.courses` (where their rules are documented): the
lattices of the formation (:func:`lattice_offsets`, :func:`column_offsets`), the slot
reassignment between phases (:func:`formation_phases`), the leader table
(:func:`leader_table`, :func:`virtual_leader`), the UAV placement with its seeded jitter
(:func:`place_uavs`), the corridor and start rules for static and moving obstacles
(:class:`Corridor`), the gap rule (:func:`footprint_clear`) and the rejection sampling that
places obstacles under these rules (:func:`place_by_rejection`). Units: m, s, deg.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np

from swarmpc.framework.core import registry, schema
from swarmpc.framework.core.errors import ConfigurationError
from swarmpc.framework.io.scenario import DEFAULT_MODEL
from swarmpc.framework.mission.formation import desired_positions
from swarmpc.framework.mission.leader import LeaderSegment, VirtualLeader

__all__ = [
    "LATTICES",
    "MAX_PLACEMENT_ATTEMPTS",
    "PATH_CHECK_STEP_M",
    "Corridor",
    "assign_slots",
    "check_duration",
    "check_start_geometry",
    "column_offsets",
    "default_model",
    "footprint_clear",
    "formation_phases",
    "lattice_offsets",
    "leader_table",
    "path_points",
    "place_by_rejection",
    "place_uavs",
    "virtual_leader",
]

#: the parameter checks this module held before the schema vocabulary
#: (:mod:`swarmpc.framework.core.schema`) did; still importable from here
_MOVED_TO_SCHEMA = (
    "check_count",
    "check_finite",
    "check_names",
    "check_pair",
    "make_params",
    "set_field",
)


def __getattr__(name: str) -> Any:
    if name in _MOVED_TO_SCHEMA:
        return getattr(schema, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


#: lattices of the formation phases
LATTICES = ("wedge", "grid", "ring")
#: draws per obstacle before a generator gives up
MAX_PLACEMENT_ATTEMPTS = 2000
#: spacing (m) of the points on which the corridor rule is checked
PATH_CHECK_STEP_M = 0.25
#: rounding of generated positions (m) and the separation it may cost (two points, m)
_POS_DECIMALS = 3
_ROUNDING_SLACK_M = 0.002


# --------------------------------------------------------------------------- parameter checks


def check_duration(p: Any, duration_s: float) -> None:
    """``duration_s`` (s) must be a whole number of samples ``p.dt_s`` (path ``duration_s``)."""
    steps = duration_s / p.dt_s
    if abs(steps - round(steps)) > 1e-9 * max(1.0, steps):
        raise ConfigurationError(
            f"must be a multiple of dt_s={p.dt_s!r} s, got {duration_s!r}", "duration_s"
        )


def check_start_geometry(p: Any, rp: float) -> None:
    """The start rules shared by the generators, on ``p.slot_spacing_m``, ``p.jitter_m``,
    ``p.separation_margin_m``, ``p.altitude_m`` and ``p.speed_mps`` (m, m/s): UAVs start at
    least ``2 R^p + separation_margin_m`` apart, their envelope above the ground z = 0, and the
    speed is inside the model's bounds. ``rp`` is R^p (m).

    Raises
    ------
    ConfigurationError
        Path ``slot_spacing_m``, ``altitude_m`` or ``speed_mps``.
    """
    need = 2 * rp + p.separation_margin_m
    have = p.slot_spacing_m - 2 * p.jitter_m - _ROUNDING_SLACK_M
    if have < need:
        raise ConfigurationError(
            f"slot_spacing_m - 2 jitter_m - 0.002 must be >= 2 R^p + separation_margin_m "
            f"= {need:g} m so that UAVs start apart, got {have:g} m "
            f"(slot_spacing_m={p.slot_spacing_m:g}, jitter_m={p.jitter_m:g})",
            "slot_spacing_m",
        )
    if p.altitude_m - p.jitter_m <= rp:
        raise ConfigurationError(
            f"altitude_m - jitter_m must exceed R^p = {rp:g} m (no UAV starts in the "
            f"ground), got altitude_m={p.altitude_m:g}",
            "altitude_m",
        )
    model = default_model()
    if not model.v_min <= p.speed_mps <= model.v_max:
        raise ConfigurationError(
            f"must be inside the model's speed bounds [{model.v_min:g}, {model.v_max:g}] "
            f"m/s, got {p.speed_mps!r}",
            "speed_mps",
        )


def default_model() -> Any:
    """An instance of the default motion model (its Table 5 bounds size the leader's turn)."""
    return registry.models.get(DEFAULT_MODEL)()


def _centred(n: int, width: int) -> list[int]:
    """``n`` of the ``width`` positions of a row, the most central first, returned in order."""
    order = sorted(range(width), key=lambda j: (abs(2 * j - (width - 1)), j))
    return sorted(order[:n])


def _wedge(n: int, s: float) -> np.ndarray:
    pitch = math.ceil(s * math.sqrt(3.0) / 2.0 * 1000.0) / 1000.0
    rows = []
    r = 0
    while len(rows) < n:
        for j in _centred(min(r + 1, n - len(rows)), r + 1):
            rows.append((round((j - r / 2) * s, 6), round(-r * pitch, 6), 0.0))
        r += 1
    return np.array(rows, dtype=float)


def _grid(n: int, s: float, cols: int | None = None) -> np.ndarray:
    cols = math.ceil(math.sqrt(n)) if cols is None else cols
    rows = []
    i = 0
    while len(rows) < n:
        for j in _centred(min(cols, n - len(rows)), cols):
            rows.append((round((j - (cols - 1) / 2) * s, 6), round(-i * s, 6), 0.0))
        i += 1
    return np.array(rows, dtype=float)


def _ring(n: int, s: float) -> np.ndarray:
    if n == 1:
        return np.zeros((1, 3))
    rows = []
    j = 1
    while len(rows) < n:
        m = min(6 * j, n - len(rows))  # ring j holds up to 6 j slots
        for i in range(m):
            a = 2.0 * math.pi * i / m  # from ahead (+y) towards the right (+x)
            rows.append((round(j * s * math.sin(a), 6) + 0.0, round(j * s * math.cos(a), 6), 0.0))
        j += 1
    return np.array(rows, dtype=float)


def lattice_offsets(shape: str, n: int, spacing: float) -> np.ndarray:
    """Body-frame slot offsets of a lattice (see the module docstring).

    Parameters
    ----------
    shape
        ``"wedge"``, ``"grid"`` or ``"ring"``.
    n
        Number of slots, >= 1.
    spacing
        Pitch s (m), > 0; every pair of slots is at least ``spacing`` apart (minus the
        rounding of the offsets to 1e-6 m).

    Returns
    -------
    numpy.ndarray
        Shape (n, 3): ``(x_rd, y_rd, z_rd)`` (m), x right, y ahead, z up (eq. 6), in lattice
        order (wedge and grid: front row first, left to right; ring: inner ring first,
        clockwise seen from above starting ahead).
    """
    if shape not in LATTICES:
        raise ConfigurationError(f"unknown lattice {shape!r} (allowed: {', '.join(LATTICES)})")
    build = {"wedge": _wedge, "grid": _grid, "ring": _ring}[shape]
    return build(n, spacing)


def column_offsets(n: int, spacing: float, abreast: int) -> np.ndarray:
    """Slots of a column ``abreast`` UAVs wide (a line when ``abreast >= n``).

    Rows of ``abreast`` slots at pitch ``spacing`` (m) across, centred on the leader's track;
    ``ceil(n / abreast)`` rows at pitch ``spacing`` along it, centred on the leader (rows ahead
    of and behind it); the last row takes the most central positions. Every pair of slots is
    at least ``spacing`` apart.

    Returns
    -------
    numpy.ndarray
        Shape (n, 3), m, leader body frame (eq. 6), front row first, left to right.
    """
    cols = max(1, min(int(abreast), n))
    slots = _grid(n, spacing, cols)
    rows = math.ceil(n / cols)
    slots[:, 1] = np.round(slots[:, 1] + (rows - 1) / 2 * spacing, 6) + 0.0
    return slots


def assign_slots(prev: np.ndarray, slots: np.ndarray) -> np.ndarray:
    """``slots`` reordered so that row i is UAV i's slot: least summed squared displacement."""
    from scipy.optimize import linear_sum_assignment  # deferred: scipy.optimize (slow to import)

    cost = ((prev[:, None, :] - slots[None, :, :]) ** 2).sum(axis=-1)
    rows, cols = linear_sum_assignment(cost)
    out = np.empty_like(slots)
    out[rows] = slots[cols]
    return out


def formation_phases(
    phases: Sequence[tuple[float, float, str, np.ndarray]],
) -> list[dict[str, Any]]:
    """``[[formation]]`` tables of consecutive phases ``(t_start_s, t_end_s, shape, slots)``.

    The first phase's slots are taken in their order (UAV i takes slot i); every later phase's
    slots are assigned to the UAVs by :func:`assign_slots` against the previous phase.
    """
    out = []
    prev = None
    for t0, t1, shape, slots in phases:
        if prev is not None:
            slots = assign_slots(prev, slots)
        prev = slots
        out.append({"t_start_s": t0, "t_end_s": t1, "shape": shape, "offsets_m": slots.tolist()})
    return out


def leader_table(
    speed_mps: float,
    heading_deg: float,
    altitude_m: float,
    turns: Sequence[tuple[float, float, float]],
) -> dict[str, Any]:
    """``[leader]`` table: start at ``(0, 0, altitude_m)`` (m) with yaw ``heading_deg`` (deg),
    constant speed (m/s) and altitude; ``turns`` lists the segments ``(t_start_s, t_end_s,
    yaw_rate_degps)`` (Table 3 format)."""
    return {
        "x_m": 0.0,
        "y_m": 0.0,
        "z_m": altitude_m,
        "v_mps": speed_mps,
        "psi_deg": heading_deg,
        "lambda_mps": 0.0,
        "segments": [
            {
                "t_start_s": a,
                "t_end_s": b,
                "v_mps": speed_mps,
                "yaw_rate_degps": rate,
                "climb_rate_mps": 0.0,
            }
            for a, b, rate in turns
        ],
    }


def virtual_leader(table: Mapping[str, Any], dt: float) -> VirtualLeader:
    """The leader exactly as :mod:`swarmpc.framework.io.scenario` builds it from ``table``."""
    segs = [
        LeaderSegment(
            t_start=s["t_start_s"],
            t_end=s["t_end_s"],
            v=s["v_mps"],
            yaw_rate=math.radians(s["yaw_rate_degps"]),
            climb_rate=s["climb_rate_mps"],
        )
        for s in table["segments"]
    ]
    x0 = [table["x_m"], table["y_m"], table["v_mps"], math.radians(table["psi_deg"])]
    return VirtualLeader(np.array([*x0, table["z_m"], table["lambda_mps"]]), segs, dt)


def path_points(
    leader: VirtualLeader, n_steps: int, velocity: Sequence[float] | None = None
) -> np.ndarray:
    """Points (m, shape (P, 3)) at most PATH_CHECK_STEP_M apart on the leader's sampled path.

    With ``velocity`` (m/s, an obstacle's ``velocity_mps``) the path is the one seen from the
    obstacle's frame, ``p(t) - velocity * t``: both motions are linear between two samples,
    so the relative path is again the polyline through the shifted samples.
    """
    pos = leader.states(n_steps + 1)[:, [0, 1, 4]]
    if velocity is not None:
        pos = pos - np.asarray(velocity, float) * (leader.dt * np.arange(n_steps + 1))[:, None]
    chord = float(np.max(np.linalg.norm(np.diff(pos, axis=0), axis=1), initial=0.0))
    m = max(1, math.ceil(chord / PATH_CHECK_STEP_M))
    u = np.arange(m) / m
    pts = pos[:-1, None, :] + u[None, :, None] * np.diff(pos, axis=0)[:, None, :]
    return np.concatenate([pts.reshape(-1, 3), pos[-1:]], axis=0)


class Corridor:
    """The corridor and start rules of the module docstring, for static and moving obstacles.

    Parameters
    ----------
    leader, n_steps
        The virtual leader and the number of samples of the mission.
    start_points
        Initial UAV positions and first-phase slots at t = 0 (m), shape (P, 3).
    leader_clearance_m, start_clearance_m
        Required signed distance (m) from the leader's path (a moving obstacle: in its frame,
        i.e. from the leader where it is at each time) and from the start points.
    """

    def __init__(
        self,
        leader: VirtualLeader,
        n_steps: int,
        start_points: np.ndarray,
        leader_clearance_m: float,
        start_clearance_m: float,
    ) -> None:
        self.leader, self.n_steps = leader, n_steps
        self.start_points = np.asarray(start_points, dtype=float)
        self.leader_clearance_m, self.start_clearance_m = leader_clearance_m, start_clearance_m
        self._paths: dict[tuple[float, ...] | None, np.ndarray] = {}

    def path(self, velocity: Sequence[float] | None = None) -> np.ndarray:
        """:func:`path_points` for ``velocity`` (cached), shape (P, 3), m."""
        key = None if velocity is None else tuple(float(v) for v in velocity)
        if key not in self._paths:
            self._paths[key] = path_points(self.leader, self.n_steps, key)
        return self._paths[key]

    def clearance(self, table: Mapping[str, Any]) -> tuple[float, float]:
        """Smallest signed distance (m) of the obstacle ``table`` (a registered kind, optional
        ``velocity_mps``) to the leader's path and to the start points."""
        config = {k: v for k, v in table.items() if k != "velocity_mps"}
        obstacle = registry.obstacles.get(table["kind"]).from_config(config, "obstacles")
        path = self.path(table.get("velocity_mps"))
        return (
            float(np.min(obstacle.signed_distance(path))),
            float(np.min(obstacle.signed_distance(self.start_points))),
        )

    def with_gap(
        self, gap: float | None
    ) -> Callable[[Mapping[str, Any], Sequence[Mapping[str, Any]]], bool]:
        """The ``accept`` rule of :func:`place_by_rejection`: the gap rule
        (:func:`footprint_clear`) against the obstacles placed, then :meth:`admits`."""

        def accept(table: Mapping[str, Any], placed: Sequence[Mapping[str, Any]]) -> bool:
            return footprint_clear(table, placed, gap) and self.admits(table)

        return accept

    def admits(self, table: Mapping[str, Any]) -> bool:
        """Both rules hold (the path is checked against ``leader_clearance_m + 0.125`` m: a
        signed distance is 1-Lipschitz and the points are at most 0.25 m apart)."""
        path_clear, start_clear = self.clearance(table)
        return (
            path_clear >= self.leader_clearance_m + PATH_CHECK_STEP_M / 2
            and start_clear >= self.start_clearance_m
        )


def place_uavs(
    leader0: np.ndarray,
    slots: np.ndarray,
    jitter_m: float,
    speed_mps: float,
    heading_deg: float,
    rng: np.random.Generator,
) -> tuple[list[dict[str, Any]], np.ndarray]:
    """``[[uavs]]`` tables: UAV i at slot i (eq. 6 at t = 0) plus the seeded jitter.

    Parameters
    ----------
    leader0
        The leader's initial state (model order), shape (6,).
    slots
        First-phase offsets (m), shape (n, 3).
    jitter_m
        Radius of the horizontal jitter disc and half-range of the vertical jitter (m).
    speed_mps, heading_deg
        Every UAV's initial speed (m/s) and yaw (deg); vertical speed 0.
    rng
        The jitter's generator.

    Returns
    -------
    tuple
        The tables (positions rounded to the millimetre) and the start points (m), shape
        (2 n, 3): the initial positions, then the slots at t = 0.
    """
    n = slots.shape[0]
    world = desired_positions(leader0, slots)  # eq. 6 at t = 0, (n, 3)
    rad = jitter_m * np.sqrt(rng.uniform(0.0, 1.0, n))
    ang = rng.uniform(0.0, 2.0 * math.pi, n)
    dz = rng.uniform(-jitter_m, jitter_m, n)
    pos = world + np.stack([rad * np.cos(ang), rad * np.sin(ang), dz], axis=1)
    pos = np.round(pos, _POS_DECIMALS) + 0.0  # + 0.0: no negative zeros in the file
    width = len(str(n))
    uavs = [
        {
            "name": f"UAV{i + 1:0{width}d}",
            "x_m": float(pos[i, 0]),
            "y_m": float(pos[i, 1]),
            "z_m": float(pos[i, 2]),
            "v_mps": speed_mps,
            "psi_deg": heading_deg,
            "lambda_mps": 0.0,
        }
        for i in range(n)
    ]
    return uavs, np.concatenate([pos, world], axis=0)


def footprint_clear(
    table: Mapping[str, Any], placed: Sequence[Mapping[str, Any]], gap: float | None
) -> bool:
    """The gap rule: the disc of ``table`` (x_m, y_m, radius_m) is at least ``gap`` m from
    every disc of ``placed`` (always true for ``gap = None``)."""
    if gap is None:
        return True
    for other in placed:
        d = math.hypot(table["x_m"] - other["x_m"], table["y_m"] - other["y_m"])
        if d - table["radius_m"] - other["radius_m"] < gap:
            return False
    return True


def place_by_rejection(
    count: int,
    drawer: Callable[[int], Callable[[], dict[str, Any]]],
    accept: Callable[[Mapping[str, Any], Sequence[Mapping[str, Any]]], bool],
    refuse: Callable[[int], ConfigurationError],
) -> list[dict[str, Any]]:
    """Place ``count`` obstacles one after the other by rejection sampling.

    Parameters
    ----------
    count
        Number of obstacles.
    drawer
        ``drawer(j)`` is called once per obstacle j (it may draw what is fixed for it, such as
        its kind) and returns the function that draws one candidate table.
    accept
        ``accept(table, placed)``: the candidate keeps the rules against the obstacles placed.
    refuse
        ``refuse(j)``: the error raised when obstacle j is not placed in
        ``MAX_PLACEMENT_ATTEMPTS`` draws.
    """
    placed: list[dict[str, Any]] = []
    for j in range(count):
        draw = drawer(j)
        for _ in range(MAX_PLACEMENT_ATTEMPTS):
            table = draw()
            if accept(table, placed):
                placed.append(table)
                break
        else:
            raise refuse(j)
    return placed
