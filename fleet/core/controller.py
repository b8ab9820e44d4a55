"""The swarm controller: one call per tick turns the live vehicles' states into turn commands.

It holds the little state the control law needs between ticks (the last valid guiding
direction, whether the geometry was degenerate, the time the centroid entered the epsilon
neighbourhood) and reports transitions as events. No I/O: the station feeds it live telemetry,
replay feeds it recorded telemetry, and both get the same ControlFrame.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from fleet.core import feedforward, seeking
from fleet.core.consensus import CommsConfig
from fleet.core.guidance import Guidance, GuidanceConfig
from fleet.core.onboard import OwnDirections, OwnStep
from fleet.records import ControlFrame, Event, EventKind


@dataclass(frozen=True)
class ControllerConfig:
    """k_gamma: 1/s. max_rate: rad/s turn-rate saturation (inf = none). degenerate_below: the
    degeneracy measure under which the geometry is reported degenerate. source: (2,) metres or
    None. epsilon: metres. hold: seconds within epsilon that count as arrived (0: first entry).
    feed_forward, feed_tau, noise_std: the feed-forward of omega_d (fleet.core.feedforward).
    guidance: the noise-robust L_hat and the faint-plume search (fleet.core.guidance), None
    for the paper's law as it is. gradient: how L_hat is formed, "paper" (eq. 4) or another
    of fleet.core.gradients.GRADIENTS ("crosswind" takes its axis from the wind given to
    `tick`).
    comms: each vehicle turns toward its own m_d^i, by consensus with those it hears
    (fleet.core.onboard; the central m_d is then formed for comparison only), None for the
    central law; comms_seed seeds its lost messages. steer: what the headings given to `tick`
    are, and so what omega turns, "course" (over ground) or "heading" (fleet.core.steering; the
    station and replay pick the angles, the law is the same)."""

    k_gamma: float
    max_rate: float = math.inf
    degenerate_below: float = 0.05
    source: tuple[float, float] | None = None
    epsilon: float = 1.0
    hold: float = 0.0
    feed_forward: str = "none"  # "none" or "estimate" (fleet.core.feedforward)
    feed_tau: float = 0.2  # s, the estimate's low-pass time constant
    noise_std: float = 0.0  # the readings' noise std, for the estimate's fade
    guidance: GuidanceConfig | None = None
    gradient: str = "paper"
    comms: CommsConfig | None = None
    comms_seed: int = 0
    steer: str = "course"

    def __post_init__(self) -> None:
        if self.comms is not None and (self.guidance is not None or self.feed_forward != "none"):
            raise ValueError("consensus flies each vehicle's own m_d: it takes no guidance "
                             "(filter, search) and no feed-forward")


class SwarmController:
    """Computes L_hat, m_d, delta and omega for the vehicles present at each tick (paper eq. 4,
    eq. 11, omega = -k_gamma delta); vehicles that are absent simply leave the sums."""

    def __init__(self, config: ControllerConfig, field=None):
        self.config = config
        self.field = field
        self._m_d: np.ndarray | None = None
        self._degenerate = False
        self._too_few = False
        self._held = False
        self._last_t = -math.inf
        self.entered_at: float | None = None
        self.arrived_at: float | None = None
        self._turn = (feedforward.TurnEstimate(config.feed_tau,
                                               feedforward.default_limit(config.k_gamma))
                      if config.feed_forward == "estimate" else None)
        self._tick_t: float | None = None
        plain = config.guidance is None or config.guidance.plain
        self._guidance = None if plain else Guidance(config.guidance)
        self._guided_t: float | None = None
        self._guided: tuple | None = None  # this tick's (L_hat, m_d, valid) from the guidance
        self._searching = False
        self._noise = None  # the std of the L_hat used, from the guidance (None: raw)
        self._own = (None if config.comms is None
                     else OwnDirections(config.comms, config.comms_seed))
        self._parts = 1  # the comms graph's parts at the last tick under consensus

    def tick(self, t_vehicle: float, t_wall: float, ids: np.ndarray, positions: np.ndarray,
             headings: np.ndarray, altitudes: np.ndarray, values: np.ndarray,
             wind: np.ndarray | None = None) -> tuple[ControlFrame, list[Event]]:
        """One control step for N live vehicles.

        positions (N, 2) metres ENU, headings (N,) rad (CCW from East), altitudes (N,) metres,
        values (N,) field readings, wind (2,) m/s the swarm's wind estimate (the axis of
        gradient "crosswind"; None or NaN: not known). Returns the frame (with omega (N,)
        rad/s to send) and the events this tick caused (too few vehicles, degenerate
        geometry, L_hat ~ 0, arrival).
        """
        cfg = self.config
        ids = np.asarray(ids, dtype=int)
        n = len(ids)
        positions = np.asarray(positions, dtype=float).reshape(n, 2)
        headings = np.asarray(headings, dtype=float).reshape(n)
        values = np.asarray(values, dtype=float).reshape(n)
        events = self._watch_count(t_vehicle, n)
        centroid, l_hat, m_d, valid, delta, omega, degen = self._law(positions, headings, values,
                                                                     wind)
        events += self._guide(t_vehicle, positions, values, l_hat, m_d, n, wind)
        if self._guidance is not None and n >= 3:
            l_hat, m_d, valid = self._guided
            delta = seeking.heading_error(headings, m_d)
            omega = seeking.turn_rate(delta, cfg.k_gamma, cfg.max_rate)
        feed = self._feed(t_vehicle, positions, l_hat, m_d, valid, wind)
        if feed:
            omega = seeking.turn_rate(delta, cfg.k_gamma, cfg.max_rate, feed)
        own = self._onboard(t_vehicle, ids, positions, headings, values, m_d if valid else None,
                            events)
        if own is not None:
            delta = own.delta
            omega = seeking.turn_rate(delta, cfg.k_gamma, cfg.max_rate)
        events += self._watch_geometry(t_vehicle, n, valid or self._searching, degen)
        distance = math.nan
        if cfg.source is not None and n > 0:
            distance = float(np.linalg.norm(centroid - np.asarray(cfg.source)))
            events.extend(self._track_arrival(t_vehicle, distance))
        sigma_c = math.nan
        if self.field is not None and n > 0:
            sigma_c = float(self.field.value(centroid))
        frame = ControlFrame(
            t_vehicle=t_vehicle, t_wall=t_wall, ids=ids, positions=positions, headings=headings,
            altitudes=np.asarray(altitudes, dtype=float).reshape(n), values=values,
            centroid=centroid, l_hat=np.asarray(l_hat), m_d=np.asarray(m_d), m_d_valid=valid,
            delta=np.asarray(delta), omega=np.asarray(omega), sigma_centroid=sigma_c,
            distance_to_source=distance, degeneracy=degen, feed_forward=feed,
            searching=self._searching,
        )
        if own is not None:
            frame = replace(frame, own_m_d=own.m_d, comms_edges=own.edges,
                            comms_parts=own.parts, worst_angle=own.worst_angle)
        return frame, events

    def _onboard(self, t: float, ids, positions, headings, values, central,
                 events: list[Event]) -> OwnStep | None:
        """Under consensus, each vehicle's own m_d^i and heading error (fleet.core.onboard),
        with an event when the comms graph splits or joins; None for the central law, and with
        fewer than three vehicles, which hold the last direction as the central law does (the
        estimates begin afresh when three fly again)."""
        if self._own is None:
            return None
        if len(ids) < 3:
            self._own.reset()
            return None
        own = self._own.step(ids, positions, headings, values, central)
        split, was = own.parts > 1, self._parts > 1
        if split != was or (split and own.parts != self._parts):
            events.append(Event(
                t, EventKind.COMMS, "warn" if split else "info",
                f"comms graph in {own.parts} parts: each part seeks on its own" if split
                else "comms graph connected again: one swarm seeking"))
        self._parts = own.parts
        return own

    def _feed(self, t: float, positions, l_hat, m_d, valid: bool, wind=None) -> float:
        """The feed-forward A of this tick (rad/s; 0 without one): the estimate of omega_d
        from the turn of m_d since the previous tick, faded by |L_hat| against the noise (of
        the L_hat formed in the tick's `wind`)."""
        if self._turn is None:
            return 0.0
        dt = 0.0 if self._tick_t is None else t - self._tick_t
        self._tick_t = t
        weight = 0.0
        if valid:
            noise = (feedforward.noise_level(self.config.noise_std, positions,
                                             self.config.gradient, wind)
                     if self._noise is None else self._noise)
            weight = feedforward.trust(l_hat, noise, True)
        return float(self._turn.update(np.asarray(m_d), valid, max(dt, 0.0), weight))

    def _guide(self, t: float, positions, values, l_hat, m_d, n: int, wind=None) -> list[Event]:
        """Run the guidance (filter and search) on this tick's readings and the law's raw
        L_hat and m_d (the first direction, before there is a previous one) when the
        controller has one and three vehicles or more fly; keeps (L_hat, m_d, valid) for the
        tick and returns the events of a search starting or ending."""
        if self._guidance is None:
            return []
        if n < 3:  # too few to seek (an event says so): the direction is held, not a leg
            self._searching = False
            return []
        dt = 0.0 if self._guided_t is None else max(t - self._guided_t, 0.0)
        self._guided_t = t
        fallback = self._m_d if self._m_d is not None else m_d
        g = self._guidance.step(positions, values, l_hat, dt, fallback, wind)
        valid = bool(g.valid)
        if valid:
            self._m_d = np.asarray(g.m_d, dtype=float)
        self._guided = (np.asarray(g.l_hat), np.asarray(g.m_d), valid)
        self._noise = float(g.noise)
        searching, was = bool(g.searching), self._searching
        self._searching = searching
        if searching == was:
            return []
        if searching:
            leg = float(self._guidance.search.unit)
            return [Event(t, EventKind.SEARCH, "warn",
                          f"no gradient above the noise (signal/noise {float(g.snr):.1f}): "
                          f"searching, an expanding square of {leg:.0f} m legs")]
        return [Event(t, EventKind.SEARCH, "info",
                      f"gradient found (signal/noise {float(g.snr):.1f}): seeking")]

    def _law(self, positions: np.ndarray, headings: np.ndarray, values: np.ndarray, wind=None):
        """The law over the N vehicles of this tick: (centroid, L_hat, m_d, valid, delta, omega,
        degeneracy). Fewer than three hold the last valid direction (m_d is not valid then)."""
        cfg, n = self.config, len(positions)
        if n == 0:
            m_d = self._m_d if self._m_d is not None else np.array([1.0, 0.0])
            return np.full(2, np.nan), np.zeros(2), m_d, False, np.zeros(0), np.zeros(0), 0.0
        centroid, degen, l_hat, m_d, valid, delta, omega = seeking.swarm_step(
            positions, headings, values, cfg.k_gamma, cfg.max_rate, self._m_d, cfg.gradient,
            wind=wind)
        degen = float(degen)
        valid = bool(valid) and n >= 3
        if n < 3 and self._m_d is not None:
            m_d = self._m_d
            delta = seeking.heading_error(headings, m_d)
            omega = seeking.turn_rate(delta, cfg.k_gamma, cfg.max_rate)
        if valid and self._guidance is None:  # with one, _guide keeps the direction flown
            self._m_d = m_d
        return centroid, l_hat, m_d, valid, delta, omega, degen

    def _watch_count(self, t: float, n: int) -> list[Event]:
        """An event when the swarm drops under three vehicles, or has three again."""
        too_few = n < 3
        if too_few == self._too_few:
            return []
        self._too_few = too_few
        return [Event(t, EventKind.SWARM, "warn" if too_few else "info",
                      f"{n} live vehicles: " + ("too few to seek, holding the last direction"
                                                if too_few else "seeking"))]

    def _watch_geometry(self, t: float, n: int, valid: bool, degen: float) -> list[Event]:
        """Events when |L_hat| ~ 0 starts holding the direction, and when the geometry becomes
        nearly degenerate or recovers."""
        cfg, events = self.config, []
        held = not valid and n >= 3
        if held != self._held:
            self._held = held
            if held:
                events.append(Event(t, EventKind.HELD, "warn",
                                    "|L_hat| ~ 0: keeping the last direction"))
        # Hysteresis: warn below the threshold, clear only well above it, so a geometry that
        # hovers at the threshold does not flood the event log.
        limit = cfg.degenerate_below * (1.5 if self._degenerate else 1.0)
        degenerate = n >= 3 and degen < limit
        if degenerate != self._degenerate:
            self._degenerate = degenerate
            events.append(Event(
                t, EventKind.DEGENERATE, "warn" if degenerate else "info",
                f"geometry {'nearly degenerate' if degenerate else 'non-degenerate again'} "
                f"(measure {degen:.3f}, threshold {cfg.degenerate_below})"))
        return events

    def _track_arrival(self, t: float, distance: float) -> list[Event]:
        self._last_t = t
        if distance >= self.config.epsilon:
            self.entered_at = None
            return []
        if self.entered_at is not None:
            return []
        self.entered_at = t
        if self.arrived_at is not None:
            return []
        self.arrived_at = t
        return [Event(t, EventKind.ARRIVAL, "info", f"centroid within epsilon = "
                      f"{self.config.epsilon:g} m of the source after {t:.1f} s")]

    @property
    def holding_done(self) -> bool:
        """True once the centroid has stayed within epsilon for `hold` seconds (hold > 0)."""
        return (
            self.config.hold > 0
            and self.entered_at is not None
            and self._last_t - self.entered_at >= self.config.hold
        )
