"""MPC settings: the paper's parameters (Tables 7 and 8) and every reading of the paper.

Every ambiguous part of the paper is a named field here with the paper's default (or the one
of docs/paper_reading.md); nothing in the problem is a silent constant.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Literal

from swarmpc.framework.core.errors import ConfigurationError
from swarmpc.framework.core.schema import check_choice, check_flag, check_integer, check_number

#: the orders of :meth:`swarmpc.framework.core.problem.MPCProblem.hazard_key`
#: (``mpc.hazard_order``)
HAZARD_ORDERS = ("earliest", "obstacles_first")

Decoupling = Literal["auto", "semi", "coupled"]


@dataclasses.dataclass(frozen=True, kw_only=True)
class MPCSettings:
    """Parameters of the per-UAV MPC problem.

    Parameters
    ----------
    horizon_long
        N_p_l of eq. 23 (Table 8: 6), used when no obstacle is detected.
    horizon_short
        N_p_s of eq. 23. The paper's value is 3; the shipped default is 4 because with 3 and
        hard clearance the swarm loses recursive feasibility at mountain 2 (README, "Departures
        from the paper"). ``--set mpc.horizon_short=3`` restores the paper's setting.
    control_horizon
        N_m (Table 8: 3). Beyond N_m the last control is held (docs/paper_reading.md, eq. 9).
    q_xy, q_z, q_xy_terminal, q_z_terminal
        Q^xy = diag(0.1, 0.1, 15) on (e_x, e_y, e_psi [rad]), Q^z = 0.1, terminal weights the
        same (Table 8, eqs. 10-11).
    r_xy, r_z
        R^xy = diag(0.001, 0.001) on (v_c, psi_c), R^z = 0.001 on z_c: the command values
        themselves are penalised (docs/paper_reading.md, eqs. 10-11).
    r_obs_xy, r_obs_z
        Basic obstacle weights r^xy = 15, r^z = 0.1 (Table 7, eqs. 12-18).
    r_uav_xy, r_uav_z
        UAV-UAV weights r_u^xy = 10, r_u^z = 20 (Table 7, eqs. 19-20).
    delta_h
        Anticipated climb per sample Delta h = 0.48 m (Table 7, eqs. 13, 18).
    delta_lambda_max
        Delta lambda_max = 4 m/s of the weight r_s^z = r^z (Delta h / (0.1 Delta lambda_max))^2.
    protection_radius
        R^p = 2 m (Table 7).
    detection_distance
        d^d = 105 m (Table 7), measured to the obstacle's surface.
    decoupling
        ``"semi"``: the paper's xy and z subproblems solved one after the other, each with
        the other's controls fixed (in the order of ``semi_order``); ``"coupled"``: all
        three controls jointly; ``"auto"`` (default): the solver's ``preferred_decoupling``
        (the PIO family and PSO: ``"semi"`` as in the paper; IPOPT: ``"coupled"``; measured
        on the paper run, semi-decoupled IPOPT hugs the clearance of the xy subproblem with
        a fixed altitude plan and flew 11 m into mountain area 2, coupled IPOPT kept every
        clearance).
    ray_only
        Use the velocity ray ahead of the UAV, not the whole line, for d^ss, d^cs, d^hs and
        z_n (docs/paper_reading.md, eqs. 12-18). True.
    delta_h_sign
        ``"away_from_centre"`` (climb above a centre below, descend below a centre above;
        docs/paper_reading.md, eqs. 13 and 18) or ``"up"`` (always climb, the literal sign of
        eqs. 13 and 18).
    detection_rule
        Eq. 23's "obstacles within detection distance": ``"avoidance_term_on"`` (an obstacle
        within d^d whose avoidance term is on; docs/paper_reading.md, eq. 23) or
        ``"within_distance"`` (literal).
    leap_when_above_footprint
        A UAV already above a finite cylinder's footprint uses the leap (z) term, eq. 16's
        comparison being meaningless there (docs/paper_reading.md, eqs. 14-16). True.
    barrier_epsilon
        The xy barrier 1/(d - R^p - R) of eqs. 12, 14, 17 and the 1/d of eqs. 19-20 are
        continued linearly (C1) below this gap (m), so they never reward penetration and stay
        finite (docs/paper_reading.md, eqs. 12, 14 and 17). 0.1 m.
    cylinder_weight_min_altitude
        Floor (m) on z_i(k) in r_c^z = r^z ((h + R^p)/z_i(k))^2 (eq. 15), which the paper leaves
        undefined for z <= 0. 1 m.
    uav_activation_distance
        The UAV-UAV terms of eqs. 19-20 are on when the current distance, or the distance of
        the UAV's nominal prediction to the higher-priority plan, is below this (m). None means
        2 R^p (the paper).
    intrusion_rule
        ``"no_growth"``: required clearance = min(R^p, current clearance) (an intrusion that
        exists at time k may not grow; the paper's start above jungle area 1,
        docs/paper_reading.md, Section 4.2, feasibility), the current clearance less the
        1e-7 m by which the regularised norms overstate a distance
        (:data:`swarmpc.framework.core.geometry.NORM_BIAS_M`), or
        ``"strict"``: clearance >= R^p always.
    intrusion_floor
        Under ``"no_growth"``, the required clearance is never below this (m):
        min(R^p, max(current clearance, intrusion_floor)). Default 0 (the rule as stated).
        With position noise the controllers plan with sqrt(3) E here (E the per-axis noise
        bound, :mod:`swarmpc.framework.mission.faults`): the "current clearance" is then measured
        from a noisy position, and a ratchet on noisy measurements would let a UAV riding on
        a surface creep into it by up to sqrt(3) E per step.
    feasibility_tolerance
        A plan is feasible when the summed positive part of its hard-constraint rows is at
        most this. Shared by every solver.
    safety_horizon
        N_s (steps): the hard rows (eq. 5, clearance, separation, workspace) are evaluated
        over max(N_p, N_s) steps, the plan continued beyond N_p by the model's continuation of
        its last control (the paper's model: a constant turn rate and climb rate), while the
        cost keeps eq. 23's N_p. Default None: the steps that cover ``safety_time_s`` at the
        scenario's tau, rounded up (:meth:`safety_steps`; 18 at the paper's 0.5 s). ``0`` is
        the paper's setting (constraints on N_p only).
    safety_time_s
        The safety horizon in seconds when ``safety_horizon`` is None. Default 9 s: the time
        the paper's model needs to turn 90 deg at Table 5's largest yaw rate (10 deg/s), so
        that a certified plan's continuation holds a whole turn away from anything ahead that
        cannot be climbed over (an unlimited storm cell, a hemisphere under a ceiling); with
        5 s a UAV heading at a 40 m storm cell was certified into a turn it could no longer
        finish (docs/safety.md, "The safety horizon"). A time, not a step count, so that a
        scenario with another tau keeps the same look-ahead.
    clearance_substeps
        M: each step's segment p(s) -> p(s+1) is cut into M sub-steps and the clearance row
        of a sub-step is the certified lower bound (f_0 + f_1 - h) / 2 of the signed distance
        along it (1-Lipschitz), so clearance holds along the whole motion, not only at the
        samples. Default 4; 0 is the paper's setting (clearance rows at the samples only).
        docs/safety.md.
    safety_layer
        ``"manoeuvres"`` (default): a plan whose rows over the safety horizon do not hold is
        replaced by the best plan of a manoeuvre library (hold, brake, climb, descend, turn
        at the rate limits and their combinations, the last certified plan shifted) whose
        rows hold; recorded per step and counted (docs/safety.md). ``"off"``: the fallback
        chain alone.
    hazard_order
        Which plan is applied when none holds every hard row (docs/safety.md, "Which plan
        when none is certified"): ``"earliest"`` (default), the plan whose first violated
        obstacle, workspace or separation row lies furthest ahead, ties broken obstacles
        first; ``"obstacles_first"``, a plan that keeps the obstacle and workspace rows
        before any other, however soon its separation rows break.
    lower_priority_rows
        True (default): a UAV also keeps the hard separation (2 R^p, along every step) from
        the plans that the *lower*-priority UAVs near it broadcast at the previous sample,
        shifted to the current one; their terms of eqs. 19-20 stay off, as in section 3.3.
        A lower-priority UAV can then always keep its own shifted plan, whatever the
        higher-priority ones decide (the priority order may change from one step to the
        next). False: the paper's rule, lower-priority UAVs are ignored. docs/safety.md.
    safety_repair_solver
        Registered solver of the safety layer's coupled re-solve (docs/safety.md); default
        ``"apcmpio"`` (a population search finds a feasible plan, or the least violation,
        where a gradient method started from an infeasible point may not); ``"own"``: the
        run's own solver.
    warm_start_projection
        True (default): the previous plan shifted by one step (the warm start of every solver,
        and the fixed altitude commands of the semi-decoupled xy subproblem of section 4.2) is
        first clipped, step by step along its own rollout from the current state, into the
        admissible box of eq. 5. The shifted plan was admissible from the state it was planned
        for; from a measured state that differs (position noise, a state the safety layer
        changed) its fixed altitude commands can break eq. 5's rate rows, which no xy control
        can repair, and the xy search then has no feasible candidate at all. False: the shifted
        plan as it is (the paper's wording).
    semi_order
        Order of the subproblems of the semi-decoupled solve (section 4.2; the xy
        subproblem frees the controls of the xy cost, the z subproblem those of the z cost,
        eqs. 21-22). ``"z_xy"`` (default): z first with the xy commands of the shifted
        previous plan, then xy with the new altitude commands. ``"xy_z"`` (the paper's
        order): xy with the altitude commands of the shifted previous plan, then z with the
        new xy commands.
        ``"leap_z_first"``: z first when an altitude term (a leap, eqs. 13, 15, 18) is on at
        this step, else xy first. ``"xy_z_xy"``: the paper's order, then xy once more with
        the new altitude commands. Measured with ``benchmarks/semi_decoupled.py`` (paper
        scenario, APCMPIO, seeds 0-9): ``z_xy`` forms the hexagon at 8.5 s and the triangle
        at 16.5 s (medians) with a closed-loop objective of 101540 [100372, 104550]; the
        paper's order 9 s, 19.5 s and 220164 [107475, 393530] (README, validation section):
        the xy subproblem of the paper's order is often infeasible against the shifted
        altitude plan (a leap decided by the previous step) and only recovered by the z
        solve, so the default keeps the paper's two subproblems and swaps their order.
    coordination
        ``"sequential"`` (default, the paper's reading): the UAVs of a step solve in priority
        order, each against the plans the higher-priority UAVs made at this step.
        ``"synchronous"``: every UAV solves at the same time against the plans all the others
        broadcast at the previous sample, shifted by one step, as a distributed swarm does;
        the higher-priority plans are kept the one-step stale-plan margin of
        :class:`swarmpc.framework.mission.faults.MarginRule` away (eq. 3's reachable deviation since
        then, 1.56 m plus the plan's own deviation from its constant-velocity continuation
        for the paper's model), so the separation rows stay sound. The UAVs of a step are
        independent, so ``--workers`` threads solve them in parallel with identical results.
        The first step (no plan broadcast yet) is sequential. Not combined with ``[faults]``
        (whose channel delays the plans itself).
    blocked_reference
        What the virtual leader does when its path runs into a structure (not in the paper,
        whose paths are all passable; :mod:`swarmpc.framework.control.holding`): ``"hold"``
        (default): when the path comes within R^p of a static box or wall with no way past it
        within ``hold_search_width_m`` (a dead end), the leader leaves it before the
        structure for a holding circle that the whole formation fits in, clear of every
        static obstacle and the workspace's sides, and flies that circle to the end;
        ``"off"`` flies the path as given. A path that is not blocked is flown as given
        either way.
    hold_yaw_rate_degps
        The leader's yaw rate on its holding circle (deg/s; default 8, within the paper's
        10 deg/s rate limit of Table 5 with room for the slots' corrections).
    hold_slot_speed_mps
        The speed (m/s) of the innermost formation slot on the holding circle (default 5,
        the paper's v_min of Table 5): the circle's radius is the formation's radius plus
        this speed over the yaw rate.
    hold_search_width_m
        How far (m) a way past a structure that the leader's path runs into is sought before
        the path is taken for a dead end: within this distance (horizontally) of the part of
        the path from this distance before the structure to this distance after it (default
        70 m: an opening, a way over or round the structure within reach is used by the
        paper's terms and the groups' rules; a way farther off, such as flying back out of a
        box canyon and round it, is not found by the MPC either).
    """

    horizon_long: int = 6
    horizon_short: int = 4
    control_horizon: int = 3
    q_xy: tuple[float, float, float] = (0.1, 0.1, 15.0)
    q_z: float = 0.1
    q_xy_terminal: tuple[float, float, float] = (0.1, 0.1, 15.0)
    q_z_terminal: float = 0.1
    r_xy: tuple[float, float] = (0.001, 0.001)
    r_z: float = 0.001
    r_obs_xy: float = 15.0
    r_obs_z: float = 0.1
    r_uav_xy: float = 10.0
    r_uav_z: float = 20.0
    delta_h: float = 0.48
    delta_lambda_max: float = 4.0
    protection_radius: float = 2.0
    detection_distance: float = 105.0
    decoupling: Decoupling = "auto"
    ray_only: bool = True
    delta_h_sign: Literal["away_from_centre", "up"] = "away_from_centre"
    detection_rule: Literal["avoidance_term_on", "within_distance"] = "avoidance_term_on"
    leap_when_above_footprint: bool = True
    barrier_epsilon: float = 0.1
    cylinder_weight_min_altitude: float = 1.0
    uav_activation_distance: float | None = None
    intrusion_rule: Literal["no_growth", "strict"] = "no_growth"
    intrusion_floor: float = 0.0
    feasibility_tolerance: float = 1e-6
    safety_horizon: int | None = None
    safety_time_s: float = 9.0
    clearance_substeps: int = 4
    safety_layer: Literal["manoeuvres", "off"] = "manoeuvres"
    hazard_order: Literal["earliest", "obstacles_first"] = "earliest"
    lower_priority_rows: bool = True
    safety_repair_solver: str = "apcmpio"
    warm_start_projection: bool = True
    coordination: Literal["sequential", "synchronous"] = "sequential"
    semi_order: Literal["xy_z", "z_xy", "leap_z_first", "xy_z_xy"] = "z_xy"
    blocked_reference: Literal["hold", "off"] = "hold"
    hold_yaw_rate_degps: float = 8.0
    hold_slot_speed_mps: float = 5.0
    hold_search_width_m: float = 70.0

    def __post_init__(self) -> None:
        for name in ("horizon_long", "horizon_short", "control_horizon"):
            check_integer(getattr(self, name), f"mpc.{name}", 1)
        if self.safety_horizon is not None:
            check_integer(
                self.safety_horizon,
                "mpc.safety_horizon",
                0,
                200,
                why="steps; 0: the prediction horizon; absent: safety_time_s",
            )
        check_number(
            self.safety_time_s,
            "mpc.safety_time_s",
            lo=0.0,
            hi=600.0,
            why="seconds of look-ahead of the hard rows (a sanity bound)",
        )
        check_integer(
            self.clearance_substeps,
            "mpc.clearance_substeps",
            0,
            64,
            why="0: clearance at the samples only",
        )
        if self.horizon_short < 2 or self.horizon_long < 2:
            raise ConfigurationError(
                "prediction horizons must be at least 2 (the first predicted position is fixed "
                "by the current state)",
                "mpc.horizon_short" if self.horizon_short < 2 else "mpc.horizon_long",
            )
        if self.control_horizon > min(self.horizon_long, self.horizon_short):
            raise ConfigurationError(
                f"must not exceed the prediction horizons ({self.horizon_short}, "
                f"{self.horizon_long}), got {self.control_horizon}",
                "mpc.control_horizon",
            )
        for name in ("q_z", "q_z_terminal", "r_z", "r_obs_xy", "r_obs_z", "r_uav_xy", "r_uav_z"):
            check_number(getattr(self, name), f"mpc.{name}", lo=0.0)
        for name, n in (("q_xy", 3), ("q_xy_terminal", 3), ("r_xy", 2)):
            v = getattr(self, name)
            if len(v) != n or not all(math.isfinite(x) and x >= 0 for x in v):
                raise ConfigurationError(
                    f"must be {n} finite numbers >= 0, got {list(v)!r}", f"mpc.{name}"
                )
        for name in (
            "delta_h",
            "delta_lambda_max",
            "protection_radius",
            "detection_distance",
            "barrier_epsilon",
            "cylinder_weight_min_altitude",
            "feasibility_tolerance",
        ):
            check_number(getattr(self, name), f"mpc.{name}", lo=0.0, strict_lo=True)
        if self.detection_distance <= self.protection_radius:
            raise ConfigurationError(
                "must exceed protection_radius (the paper requires d^d > R^p + R)",
                "mpc.detection_distance",
            )
        choices = {
            "decoupling": ("auto", "semi", "coupled"),
            "delta_h_sign": ("away_from_centre", "up"),
            "detection_rule": ("avoidance_term_on", "within_distance"),
            "intrusion_rule": ("no_growth", "strict"),
            "safety_layer": ("manoeuvres", "off"),
            "hazard_order": HAZARD_ORDERS,
            "coordination": ("sequential", "synchronous"),
            "semi_order": ("xy_z", "z_xy", "leap_z_first", "xy_z_xy"),
            "blocked_reference": ("hold", "off"),
        }
        for name, allowed in choices.items():
            check_choice(getattr(self, name), f"mpc.{name}", allowed)
        rs = self.safety_repair_solver
        if not isinstance(rs, str) or not rs.strip():
            raise ConfigurationError(
                f"must be a registered solver name or 'own', got {rs!r}",
                "mpc.safety_repair_solver",
            )
        check_flag(self.warm_start_projection, "mpc.warm_start_projection")
        check_number(
            self.hold_yaw_rate_degps,
            "mpc.hold_yaw_rate_degps",
            lo=0.0,
            hi=90.0,
            strict_lo=True,
            why="deg/s; the leader's turn rate on its holding circle",
        )
        check_number(
            self.hold_slot_speed_mps,
            "mpc.hold_slot_speed_mps",
            lo=0.0,
            strict_lo=True,
            why="m/s; the innermost slot's speed on the holding circle",
        )
        check_number(
            self.hold_search_width_m,
            "mpc.hold_search_width_m",
            lo=0.0,
            hi=1000.0,
            strict_lo=True,
            why="m; how far from the leader's path a way past a structure is sought",
        )
        check_number(
            self.intrusion_floor,
            "mpc.intrusion_floor",
            lo=0.0,
            hi=self.protection_radius,
            why=f"the upper bound is protection_radius = {self.protection_radius:g} m",
        )
        u = self.uav_activation_distance
        if u is not None:
            check_number(u, "mpc.uav_activation_distance", lo=0.0, strict_lo=True)

    def safety_steps(self, dt: float) -> int:
        """N_s (steps) at the sample period ``dt`` (s): ``safety_horizon`` when set, else
        ``ceil(safety_time_s / dt)`` (18 for 9 s at 0.5 s; a 1e-9 tolerance keeps an exact
        multiple from rounding up)."""
        if self.safety_horizon is not None:
            return int(self.safety_horizon)
        return int(math.ceil(self.safety_time_s / dt - 1e-9))

    @property
    def uav_activation(self) -> float:
        """Distance (m) below which the UAV-UAV terms of eqs. 19-20 switch on."""
        if self.uav_activation_distance is None:
            return 2.0 * self.protection_radius
        return self.uav_activation_distance

    @property
    def obstacle_z_weight(self) -> float:
        """r_s^z = r_h^z = r^z (Delta h / (0.1 Delta lambda_max))^2 of eqs. 13 and 18."""
        return self.r_obs_z * (self.delta_h / (0.1 * self.delta_lambda_max)) ** 2
