"""Communication faults between the UAVs, and the margins that keep them safe.

The paper assumes perfect links. Scenario section ``[faults]``:

``packet_loss``
    Probability in [0, 1] that one neighbour's plan does not arrive at one receiver in one
    step (independent per sender, receiver and step).
``delay_steps``
    Plans arrive this many samples after they were computed (integer >= 0). With 0 a UAV
    sees the plans of the higher-priority UAVs of the same step (the paper's setting).
``position_noise_m``
    Standard deviation sigma (m) of the measurement noise on the own position (x, y, z) the
    controller sees, and on the position of every received neighbour plan (one offset per
    plan and receiver). The true state evolves with the applied control. The noise is a
    normal distribution truncated (clipped) at ``noise_bound_sigmas`` sigma per axis: the
    bounded error the margins below are derived for.
``noise_bound_sigmas``
    Bound of the position error per axis in multiples of sigma (default 4: |e| <= 4 sigma,
    E = ``noise_bound_sigmas * position_noise_m``).
``max_plan_age_steps``
    Received plans older than this (samples) are dropped (the neighbour is then unknown to
    the receiver); younger ones are shifted to the current sample and extrapolated at their
    last velocity where they end (default 20 = 10 s at the paper's rate).
``stale_margin``
    How much of the stale-plan deviation bound (below) a receiver adds to the separation it
    keeps from a plan: ``"reachable"`` (default, the whole bound), ``"none"`` (nothing) or a
    number >= 0 (a scale on the bound).
``stale_margin_cap_m``
    Upper limit (m) of the stale-plan part of the margin (default 16 m: above the
    reachable deviation of a plan 4 samples old at the paper's values, 15.6 m, the largest
    delay of the fault grid; ``inf``: no limit). From three samples of age on the
    bound exceeds the formation's spacing; a cap trades the bound on older plans for the
    formation (see "Margins" below).
``margin_growth``
    ``"free"`` (default): the margin as computed. ``"held"``: a plan's margin never exceeds
    what the receiver already holds from it at its next sample (k + 1, fixed by the state
    at k, eq. 3), so a margin that grew (the plan aged, a message was lost) never makes the
    first separation row infeasible by itself; the receiver may not close in, but is not
    pushed out either.
``priority_hold_m``
    Distance (m) within which a pair of UAVs keeps its priority order of the previous sample
    (:func:`swarmpc.framework.control.priority.hold_order`; default 20 m; 0: the order of section
    3.3 is agreed again every sample, as over a perfect link). Over a delayed link the lower
    UAV of a pair keeps the separation row against the other's stale plan; a swap while the
    pair closes in hands the row to a UAV whose last plans did not keep it.
``mutual_margin``
    ``"closing"``: a UAV also keeps the stale-plan margin from the plan of a *lower*-priority
    UAV when the two are closing in: their constant-velocity continuations from the measured
    states come within ``2 R^p`` + that margin of each other within the safety horizon
    (:func:`closing_pair`), so both sides of a crossing keep away from where the other may
    be; other lower-priority plans are kept ``2 R^p`` away, as over a perfect link
    (default). ``"off"``: lower-priority plans always ``2 R^p``.
``launch_exchange``
    ``true`` (default): the plans of the first sample (k = 0) are exchanged before the
    launch, over a link without loss or delay (a pre-flight handshake), so that every UAV
    holds a plan of every other from the start and keeps it, aged, until the first delayed
    message arrives; ``false``: nothing is known of a neighbour before its first message
    arrives (k = delay), and the first ``delay`` samples fly without separation rows.
``seed``
    Seed of the loss and noise draws (per step: ``default_rng([seed, k])``).

A UAV uses, for each higher-priority UAV (this step's ranks), the most recent plan it has
received from it.

Margins
-------
The receiver i keeps ``2 R^p + m_j`` from the plan ``q`` of sender j it holds (the hard
separation rows of eqs. 19-20, along each step), with ``m_j`` from :class:`MarginRule`. The
plan was computed at sample ``t0`` and is ``a = k - t0`` samples old. The receiver's position
at k + 1 is fixed by its state at k (eq. 3: ``x(k+1) = x + v tau sin psi``, ...), so its
control at k first moves the position at k + 2: the first separation row it can act on is
the step k + 1 -> k + 2, which faces the sender's positions up to ``t0 + n``,
``n = a + 2``. Eq. 3 moves the position by ``tau w`` with the velocity
``w = (v sin psi, v cos psi, lambda)``; the sender applied the first command of its plan, so
its velocity at ``t0 + 1`` is the planned one, and from then on it may have re-planned. With
the bounds of :meth:`~swarmpc.models.semi_decoupled.SemiDecoupledModel.velocity_change_bounds`
(``|w(k+1) - w(k)| <= a_max tau``, ``|w - w'| <= c_max``; Table 5 and eq. 5), its true
position at ``t0 + n`` lies within

``D_reach(n) = tau sum_{l=2}^{n-1} min(c_max, a_max tau (l - 1))``

of the constant-velocity continuation ``b(n) = q[1] + (n - 1) (q[2] - q[1])`` (0 for
n <= 2; paper values a_max = 6.23 m/s^2: 0, 1.56, 4.68, 9.35, 15.6 m for a = 0 .. 4), and
the plan row the receiver holds is ``D_plan(n) = |q[n] - b(n)|`` off that continuation (the
planned accelerations and, beyond the sender's horizon, the extrapolation error). The stale
part of the margin is ``min(stale_margin_cap_m, scale (D_reach(n) + D_plan(n)))``. Without
the cap the bound is sound but, from a delay of 3 samples on, wider than the formation's
spacing (7.5 m in the paper's triangle): measured on the paper mission at a delay of 4
samples, the uncapped margins (16-27 m) made the UAVs trade clearance for separation (7
samples inside an obstacle, up to 4.5 m deep), a cap of 6 m let the separation fall to
3.1-3.4 m with a loss of 0.5, and 9 m kept both at losses 0 and 0.5. At the 18-step safety
horizon (9 s) the 9 m cap left one cell of the grid 0.22 m short along a step (noise 0.1 m,
no loss, delay 4: 3.78 m at t = 5.7 s, UAV2-UAV3, the change to the hexagon;
docs/faults/cap9_h18); 12 m kept those 18 cells but left one cell of the whole 90-cell grid
(noise 0.1 m, loss 0.3, delay 4) at 3.70 m, a pair holding plans 4 and more samples old
(docs/faults/grid90_cap12). Since the safety layer and the hard rows along every step the
uncapped bound no longer trades clearance for separation: on the 12 cells of delay 3-4,
loss 0.3-0.5 and every noise, ``inf`` and 16 m both keep >= 2 R^p with 0 collisions, but
``inf`` lets the formation fall apart (mean formation error 5.5-19.4 m, final up to 53 m)
where 16 m keeps it at 5.8-12.8 m (final 5.3-19.9 m; docs/faults/cap_study). The default
is 16 m: above the reachable part of the bound up to the grid's largest delay.

With position noise (per-axis bound E), three measurement errors separate the planned from
the true separation: the receiver's own position (its plan is off by it: x, y move with v
and psi only; z by ``e (1 - tau^2 / beta_z)`` at k + 2, at most e), the offset of the
received plan, and the sender's own error when it planned, whose effect on the continuation
is ``E sqrt(2 + g(n)^2)`` (:meth:`~swarmpc.models.semi_decoupled.SemiDecoupledModel.
measured_position_drift`: x, y exactly, z with ``g(n) = |1 - (n - 1) tau^2 / beta_z|``). The
first two are covered by planning with ``R^p + sqrt(3) E`` (which also keeps obstacles and the
workspace ``R^p`` away from the true position); the third is added to ``m_j``. With noise the
controllers also plan with the tightened model of
:meth:`~swarmpc.models.semi_decoupled.SemiDecoupledModel.tightened` (eq. 5's box computed at
the measured z still holds Table 5 on the true state). :meth:`FaultSettings.controller_view`
returns both.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from swarmpc.framework.core.errors import ConfigurationError
from swarmpc.framework.core.schema import check_choice, check_flag, check_integer, check_number

_KEYS = (
    "packet_loss",
    "delay_steps",
    "position_noise_m",
    "noise_bound_sigmas",
    "max_plan_age_steps",
    "stale_margin",
    "stale_margin_cap_m",
    "margin_growth",
    "priority_hold_m",
    "mutual_margin",
    "launch_exchange",
    "seed",
)
_STALE_WORDS = {"reachable": 1.0, "none": 0.0}


@dataclasses.dataclass(frozen=True, kw_only=True)
class FaultSettings:
    """The ``[faults]`` section (see the module docstring); defaults: perfect links."""

    packet_loss: float = 0.0
    delay_steps: int = 0
    position_noise_m: float = 0.0
    noise_bound_sigmas: float = 4.0
    max_plan_age_steps: int = 20
    stale_margin: str | float = "reachable"
    stale_margin_cap_m: float = 16.0
    margin_growth: str = "free"
    priority_hold_m: float = 20.0
    mutual_margin: str = "closing"
    launch_exchange: bool = True
    seed: int = 0

    def __post_init__(self) -> None:
        check_number(self.packet_loss, "packet_loss", lo=0.0, hi=1.0)
        for key, lo in (("delay_steps", 0), ("max_plan_age_steps", 1), ("seed", 0)):
            check_integer(getattr(self, key), key, lo)
        check_number(self.position_noise_m, "position_noise_m", lo=0.0)
        check_number(self.noise_bound_sigmas, "noise_bound_sigmas", lo=0.0, strict_lo=True)
        m = self.stale_margin
        if not (isinstance(m, str) and m in _STALE_WORDS):
            try:
                check_number(m, "stale_margin", lo=0.0)
            except ConfigurationError:
                raise ConfigurationError(
                    f'must be "reachable", "none" or a number >= 0, got {m!r}', "stale_margin"
                ) from None
        check_number(
            self.stale_margin_cap_m, "stale_margin_cap_m", lo=0.0, allow_inf=True, why="inf: no cap"
        )
        check_flag(self.launch_exchange, "launch_exchange")
        check_number(self.priority_hold_m, "priority_hold_m", lo=0.0)
        check_choice(self.mutual_margin, "mutual_margin", ("closing", "off"))
        check_choice(self.margin_growth, "margin_growth", ("held", "free"))
        if self.delay_steps >= self.max_plan_age_steps:
            raise ConfigurationError(
                f"must be below max_plan_age_steps ({self.max_plan_age_steps}), got "
                f"{self.delay_steps}",
                "delay_steps",
            )

    @property
    def active(self) -> bool:
        """Whether any fault is switched on."""
        return self.packet_loss > 0 or self.delay_steps > 0 or self.position_noise_m > 0

    @property
    def noise_bound_m(self) -> float:
        """Bound E (m) of the position error per axis: ``noise_bound_sigmas * sigma``."""
        return float(self.noise_bound_sigmas * self.position_noise_m)

    @property
    def stale_scale(self) -> float:
        """The scale on the stale-plan deviation bound (``"reachable"`` 1, ``"none"`` 0)."""
        m = self.stale_margin
        return _STALE_WORDS[m] if isinstance(m, str) else float(m)

    @classmethod
    def from_config(cls, table: Mapping[str, Any], path: str = "faults") -> FaultSettings:
        """Build from the ``[faults]`` table (ConfigurationError naming ``faults.<key>``)."""
        unknown = sorted(set(table) - set(_KEYS))
        if unknown:
            raise ConfigurationError(
                f"unknown key (allowed: {', '.join(_KEYS)})", f"{path}.{unknown[0]}"
            )
        try:
            return cls(**dict(table))
        except ConfigurationError as exc:
            raise ConfigurationError(exc.reason, f"{path}.{exc.path}") from None

    def to_config(self) -> dict[str, Any]:
        """The ``[faults]`` table :meth:`from_config` reads back."""
        return {k: getattr(self, k) for k in _KEYS}

    # --- what the controllers plan with ------------------------------------------------
    def controller_view(self, model: Any, settings: Any, dt: float) -> tuple[Any, Any]:
        """The model and MPC settings the controllers plan with under these faults.

        Without position noise: ``(model, settings)`` unchanged. With noise (per-axis bound
        E = :attr:`noise_bound_m`): ``model.tightened(E, dt)`` (Table 5 on the true state,
        eq. 3) and the settings with ``protection_radius = R^p + sqrt(3) E`` (the largest
        Euclidean own-position error: obstacles, the workspace and, twice, the separation
        rows cover the receiver's own error and the offset of a received plan) and
        ``intrusion_floor = sqrt(3) E`` (an intrusion of the no-growth rule is judged from a
        measured position: the required clearance never drops below the error bound, so the
        true clearance stays >= 0).

        Parameters
        ----------
        model
            The motion model of the scenario (the true dynamics).
        settings
            The scenario's :class:`~swarmpc.framework.core.settings.MPCSettings`.
        dt
            Sample period (s).

        Raises
        ------
        ConfigurationError
            With noise, a model without ``tightened`` or one the error leaves without an
            admissible vertical rate (naming ``faults.position_noise_m``).
        """
        e = self.noise_bound_m
        if e <= 0:
            return model, settings
        try:
            planned = model.tightened(e, dt)
        except ConfigurationError as exc:
            raise ConfigurationError(exc.reason, "faults.position_noise_m") from None
        if planned is None:
            raise ConfigurationError(
                f"model {getattr(model, 'name', type(model).__name__)!r} cannot tighten its "
                "limits for position noise (its tightened() returns None)",
                "faults.position_noise_m",
            )
        rp = settings.protection_radius + math.sqrt(3.0) * e
        floor = max(settings.intrusion_floor, math.sqrt(3.0) * e)
        return planned, dataclasses.replace(
            settings, protection_radius=rp, intrusion_floor=min(floor, rp)
        )

    def margin_rule(self, model: Any, dt: float) -> MarginRule:
        """The :class:`MarginRule` of these faults for ``model`` (the true dynamics)."""
        scale = self.stale_scale
        bounds = model.velocity_change_bounds()
        if bounds is None and scale > 0:
            raise ConfigurationError(
                f"model {getattr(model, 'name', type(model).__name__)!r} has no "
                'velocity_change_bounds; use stale_margin = "none"',
                "faults.stale_margin",
            )
        a_max, c_max = bounds if bounds is not None else (0.0, 0.0)
        e = self.noise_bound_m
        drifts = [
            model.measured_position_drift(dt, n) for n in range(1, self.max_plan_age_steps + 3)
        ]
        if e > 0 and any(g is None for g in drifts):
            raise ConfigurationError(
                f"model {getattr(model, 'name', type(model).__name__)!r} has no "
                "measured_position_drift",
                "faults.position_noise_m",
            )
        gains = tuple(1.0 if g is None else g for g in drifts)
        return MarginRule(
            dt=float(dt),
            a_max=float(a_max),
            c_max=float(c_max),
            scale=scale,
            cap_m=float(self.stale_margin_cap_m),
            noise_bound_m=e,
            noise_gains=gains,
        )


@dataclasses.dataclass(frozen=True)
class MarginRule:
    """Extra separation (m) a receiver keeps from a received plan (module docstring).

    Parameters
    ----------
    dt
        Sample period tau (s).
    a_max, c_max
        Velocity-change bounds of the sender's model: ``|w(k+1) - w(k)| <= a_max tau``
        (m/s^2) and ``|w - w'| <= c_max`` (m/s), w the velocity of eq. 3.
    scale
        Scale on the stale-plan bound (``stale_margin``).
    cap_m
        Upper limit of the stale part (m).
    noise_bound_m
        Per-axis bound E of the position error (m).
    noise_gains
        ``g(n)`` of the sender's own z error for n = 1, 2, ... (dimensionless).
    """

    dt: float
    a_max: float
    c_max: float
    scale: float
    cap_m: float
    noise_bound_m: float
    noise_gains: tuple[float, ...]

    def reach(self, n: int) -> float:
        """``D_reach(n)`` (m): how far re-planning can have moved the sender from the
        constant-velocity continuation of its plan ``n`` samples after it was made."""
        tau = self.dt
        return float(
            sum(tau * min(self.c_max, self.a_max * tau * (j - 1)) for j in range(2, int(n)))
        )

    def stale(self, positions: np.ndarray, age: int) -> float:
        """The stale part (m): ``min(cap, scale (D_reach(n) + D_plan(n)))``, n = age + 2.

        Parameters
        ----------
        positions
            The plan as sent, shape (m, 3) (m), row 0 at the sample it was computed.
        age
            Samples since then (>= 0).
        """
        if self.scale <= 0:
            return 0.0
        n = int(age) + 2
        q = extend_plan(np.asarray(positions, dtype=float), n + 1)
        ballistic = q[1] + (n - 1) * (q[2] - q[1]) if len(q) > 2 else q[min(n, len(q) - 1)]
        dev = float(np.linalg.norm(q[n] - ballistic))
        return min(self.cap_m, self.scale * (self.reach(n) + dev))

    def noise(self, age: int) -> float:
        """The sender's own measurement error at n = age + 2 (m): ``E sqrt(2 + g(n)^2)``."""
        if self.noise_bound_m <= 0:
            return 0.0
        g = self.noise_gains[min(int(age) + 1, len(self.noise_gains) - 1)]
        return float(self.noise_bound_m * math.sqrt(2.0 + g * g))

    def margin(self, positions: np.ndarray, age: int) -> float:
        """The margin (m) of a plan ``age`` samples old: :meth:`stale` + :meth:`noise`."""
        return self.stale(positions, age) + self.noise(age)


def held_margin(margin: float, own_next: np.ndarray, plan_next: np.ndarray, base: float) -> float:
    """``margin_growth = "held"``: the margin (m) limited to what the receiver holds at k + 1.

    Parameters
    ----------
    margin
        The margin of :class:`MarginRule` (m).
    own_next
        The receiver's position at k + 1 (m, (3,)), fixed by its state at k (eq. 3).
    plan_next
        The received plan's position at k + 1 (m, (3,)).
    base
        The separation every plan gets anyway, 2 R^p (of the planning settings, m).

    Returns
    -------
    float
        ``min(margin, max(0, |own_next - plan_next| - base))``.
    """
    held = float(np.linalg.norm(np.asarray(own_next) - np.asarray(plan_next))) - base
    return float(min(margin, max(held, 0.0)))


def closing_pair(
    p_i: np.ndarray, v_i: np.ndarray, p_j: np.ndarray, v_j: np.ndarray, horizon_s: float
) -> float:
    """Smallest distance (m) of two UAVs continued at constant velocity over ``horizon_s``.

    Parameters
    ----------
    p_i, v_i, p_j, v_j
        Positions (m, (3,)) and velocities (m/s, (3,)) of the two UAVs.
    horizon_s
        How far ahead (s), >= 0.

    Returns
    -------
    float
        ``min_{0 <= t <= horizon_s} |(p_i - p_j) + t (v_i - v_j)|``.
    """
    r = np.asarray(p_i, float) - np.asarray(p_j, float)
    w = np.asarray(v_i, float) - np.asarray(v_j, float)
    ww = float(w @ w)
    t = 0.0 if ww <= 0.0 else min(max(-float(r @ w) / ww, 0.0), float(horizon_s))
    return float(np.linalg.norm(r + t * w))


def extend_plan(q: np.ndarray, rows: int) -> np.ndarray:
    """Positions (m, 3) continued to at least ``rows`` rows at the last velocity."""
    if len(q) >= rows:
        return q
    vel = q[-1] - q[-2] if len(q) >= 2 else np.zeros(3)
    return np.vstack([q, q[-1] + vel * np.arange(1, rows - len(q) + 1)[:, None]])


@dataclasses.dataclass
class _Message:
    sent: int  # sample at which the plan was computed
    arrives: int
    positions: np.ndarray  # (m, 3), row 0 at sample ``sent``


@dataclasses.dataclass(frozen=True)
class ReceivedPlan:
    """A neighbour's plan as a receiver holds it at sample k.

    Parameters
    ----------
    positions
        Positions from sample k on, shape (horizon + 1, 3) (m), extrapolated at the last
        velocity, with the receiver's measurement offset.
    sent
        Sample at which the sender computed it.
    age
        ``k - sent`` (samples).
    margin
        Extra separation (m) of :class:`MarginRule` (0 without a rule).
    """

    positions: np.ndarray
    sent: int
    age: int
    margin: float


class Channel:
    """The links between the UAVs of one run: losses, delays and the receivers' mailboxes.

    Parameters
    ----------
    faults
        Fault settings.
    n_uav
        Number of UAVs.
    margins
        Rule of the extra separation of received plans (None: 0).
    """

    def __init__(self, faults: FaultSettings, n_uav: int, margins: MarginRule | None = None):
        self.faults = faults
        self.n_uav = int(n_uav)
        self.margins = margins
        self._pending: list[tuple[int, int, _Message]] = []  # (receiver, sender, message)
        self._latest: dict[tuple[int, int], _Message] = {}  # (receiver, sender) -> newest
        self.sent = 0
        self.lost = 0
        #: largest margin (m) handed out so far
        self.max_margin = 0.0

    def rng(self, k: int, stream: int) -> np.random.Generator:
        """Deterministic generator of step ``k`` (stream 0: losses, 1: noise)."""
        return np.random.default_rng([self.faults.seed, int(k), int(stream)])

    def _noise(self, rng: np.random.Generator, shape: tuple[int, ...]) -> np.ndarray:
        """Normal noise of sigma ``position_noise_m`` clipped at the bound E per axis."""
        e = self.faults.noise_bound_m
        return np.clip(rng.normal(0.0, self.faults.position_noise_m, shape), -e, e)

    def measure(self, k: int, states: np.ndarray, position_indices: tuple) -> np.ndarray:
        """The states the controllers see at ``k``: positions with measurement noise."""
        if self.faults.position_noise_m <= 0:
            return states
        out = np.array(states, dtype=float)
        idx = list(position_indices)
        out[:, idx] += self._noise(self.rng(k, 1), (len(out), 3))
        return out

    def broadcast(self, k: int, sender: int, positions: np.ndarray, launch: bool = False) -> None:
        """Send ``sender``'s plan (positions (m, 3), row 0 at sample ``k``) to every other UAV.

        ``launch``: the pre-flight exchange of ``launch_exchange`` (no loss, no delay; not
        counted in :attr:`sent` / :attr:`lost`)."""
        if launch:
            lost, arrives = np.zeros(self.n_uav, dtype=bool), k
        else:
            lost = self.rng(k, 2 + sender).random(self.n_uav) < self.faults.packet_loss
            arrives = k + self.faults.delay_steps
        for r in range(self.n_uav):
            if r == sender:
                continue
            if not launch:
                self.sent += 1
                self.lost += int(lost[r])
            if not lost[r]:
                msg = _Message(k, arrives, np.array(positions, dtype=float))
                self._pending.append((r, sender, msg))

    def deliver(self, k: int) -> None:
        """Move the messages that have arrived by sample ``k`` into the mailboxes."""
        keep = []
        for r, s, msg in self._pending:
            if msg.arrives <= k:
                old = self._latest.get((r, s))
                if old is None or msg.sent > old.sent:
                    self._latest[(r, s)] = msg
            else:
                keep.append((r, s, msg))
        self._pending = keep

    def received(self, k: int, receiver: int, sender: int, horizon: int) -> ReceivedPlan | None:
        """The newest plan of ``sender`` at ``receiver`` at sample ``k`` (None if nothing
        usable has arrived): positions from k on (``horizon + 1`` rows), its age and margin."""
        msg = self._latest.get((receiver, sender))
        if msg is None or k - msg.sent > self.faults.max_plan_age_steps:
            return None
        lag = k - msg.sent
        q = extend_plan(msg.positions, lag + horizon + 1)[lag : lag + horizon + 1]
        if self.faults.position_noise_m > 0:
            rng = np.random.default_rng([self.faults.seed, k, 3, receiver, sender])
            q = q + self._noise(rng, (3,))
        margin = self.margins.margin(msg.positions, lag) if self.margins is not None else 0.0
        self.max_margin = max(self.max_margin, margin)
        return ReceivedPlan(positions=q, sent=msg.sent, age=lag, margin=margin)

    def plan_for(self, k: int, receiver: int, sender: int, horizon: int) -> np.ndarray | None:
        """The positions of :meth:`received` (None if nothing usable has arrived)."""
        got = self.received(k, receiver, sender, horizon)
        return None if got is None else got.positions
