"""Communication faults between the UAVs (issue 7; the paper assumes perfect links).

Scenario section ``[faults]``:

``packet_loss``
    Probability in [0, 1] that one neighbour's plan does not arrive at one receiver in one
    step (independent per sender, receiver and step).
``delay_steps``
    Plans arrive this many samples after they were computed (integer >= 0). With 0 a UAV
    sees the plans of the higher-priority UAVs of the same step (the paper's setting).
``position_noise_m``
    Standard deviation (m) of the measurement noise on the own position (x, y, z) the
    controller sees, and on the position of every received neighbour plan (one offset per
    plan and receiver). The true state evolves with the applied control.
``max_plan_age_steps``
    Received plans older than this (samples) are dropped (the neighbour is then unknown to
    the receiver); younger ones are shifted to the current sample and extrapolated at their
    last velocity where they end (default 20 = 10 s at the paper's rate).
``seed``
    Seed of the loss and noise draws (per step: ``default_rng([seed, k])``).

A UAV uses, for each higher-priority UAV (this step's ranks), the most recent plan it has
received from it.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from swarmpc.framework.errors import ConfigurationError

_KEYS = ("packet_loss", "delay_steps", "position_noise_m", "max_plan_age_steps", "seed")


@dataclasses.dataclass(frozen=True, kw_only=True)
class FaultSettings:
    """The ``[faults]`` section (see the module docstring); defaults: perfect links."""

    packet_loss: float = 0.0
    delay_steps: int = 0
    position_noise_m: float = 0.0
    max_plan_age_steps: int = 20
    seed: int = 0

    def __post_init__(self) -> None:
        p = self.packet_loss
        if isinstance(p, bool) or not isinstance(p, int | float) or not 0.0 <= p <= 1.0:
            raise ConfigurationError(f"must be a number in [0, 1], got {p!r}", "packet_loss")
        for key, lo in (("delay_steps", 0), ("max_plan_age_steps", 1), ("seed", 0)):
            v = getattr(self, key)
            if isinstance(v, bool) or not isinstance(v, int) or v < lo:
                raise ConfigurationError(f"must be an integer >= {lo}, got {v!r}", key)
        s = self.position_noise_m
        if (
            isinstance(s, bool)
            or not isinstance(s, int | float)
            or not (math.isfinite(s) and s >= 0)
        ):
            raise ConfigurationError(f"must be a finite number >= 0, got {s!r}", "position_noise_m")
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


@dataclasses.dataclass
class _Message:
    sent: int  # sample at which the plan was computed
    arrives: int
    positions: np.ndarray  # (m, 3), row 0 at sample ``sent``


class Channel:
    """The links between the UAVs of one run: losses, delays and the receivers' mailboxes.

    Parameters
    ----------
    faults
        Fault settings.
    n_uav
        Number of UAVs.
    """

    def __init__(self, faults: FaultSettings, n_uav: int) -> None:
        self.faults = faults
        self.n_uav = int(n_uav)
        self._pending: list[tuple[int, int, _Message]] = []  # (receiver, sender, message)
        self._latest: dict[tuple[int, int], _Message] = {}  # (receiver, sender) -> newest
        self.sent = 0
        self.lost = 0

    def rng(self, k: int, stream: int) -> np.random.Generator:
        """Deterministic generator of step ``k`` (stream 0: losses, 1: noise)."""
        return np.random.default_rng([self.faults.seed, int(k), int(stream)])

    def measure(self, k: int, states: np.ndarray, position_indices: tuple) -> np.ndarray:
        """The states the controllers see at ``k``: positions with measurement noise."""
        sigma = self.faults.position_noise_m
        if sigma <= 0:
            return states
        out = np.array(states, dtype=float)
        idx = list(position_indices)
        out[:, idx] += self.rng(k, 1).normal(0.0, sigma, (len(out), 3))
        return out

    def broadcast(self, k: int, sender: int, positions: np.ndarray) -> None:
        """Send ``sender``'s plan (positions (m, 3), row 0 at sample ``k``) to every other UAV."""
        lost = self.rng(k, 2 + sender).random(self.n_uav) < self.faults.packet_loss
        for r in range(self.n_uav):
            if r == sender:
                continue
            self.sent += 1
            if lost[r]:
                self.lost += 1
                continue
            msg = _Message(k, k + self.faults.delay_steps, np.array(positions, dtype=float))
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

    def plan_for(self, k: int, receiver: int, sender: int, horizon: int) -> np.ndarray | None:
        """The newest plan of ``sender`` at ``receiver``, as positions from sample ``k`` on
        (``horizon + 1`` rows, extrapolated at the last velocity), with the receiver's
        measurement noise; None if nothing usable has arrived."""
        msg = self._latest.get((receiver, sender))
        if msg is None or k - msg.sent > self.faults.max_plan_age_steps:
            return None
        q = msg.positions
        lag = k - msg.sent
        need = lag + horizon + 1
        if len(q) < need:
            vel = q[-1] - q[-2] if len(q) >= 2 else np.zeros(3)
            q = np.vstack([q, q[-1] + vel * np.arange(1, need - len(q) + 1)[:, None]])
        q = q[lag:need]
        sigma = self.faults.position_noise_m
        if sigma > 0:
            noise = np.random.default_rng([self.faults.seed, k, 3, receiver, sender])
            q = q + noise.normal(0.0, sigma, 3)
        return q
