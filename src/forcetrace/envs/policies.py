"""Reference policies for `ContourTraceEnv`: the paper's algorithm as a policy on the observation.

The paper's rules (section 3, Figure 7) read the force in the observation and answer with one
step of the set point: below contact (eq 70), turn towards the last contact force by bisection
(Figure 10); in contact but outside the band of eq 71, move one band step along F (too light)
or against it (too hard), at most ``max_band_corrections`` times before stepping anyway; in the
band, step dr at a right angle to F (eqs 72-73, the part on the probe's left).

The ``improved`` variant adds corner anticipation: the right-angle step shrinks where the force
turned quickly over the last steps (a corner), down to a quarter of dr.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from forcetrace.envs.contour_trace import ContourTraceEnv, bisect, right_angle
from forcetrace.errors import UsageError

Policy = Callable[[np.ndarray], np.ndarray]
"""Maps an observation (16,) to an action (2,) of the continuous action space."""

POLICIES = ("paper", "improved")


def reference_policy(env: ContourTraceEnv, *, algorithm: str = "paper") -> Policy:
    """A policy that traces as the paper's algorithm does, from the observation alone.

    Args:
        env: The environment (its config's thresholds and steps, its ``max_step_m``); it must
            have the continuous action space.
        algorithm: "paper" or "improved" (corner anticipation, see the module doc).

    Returns:
        A stateful callable observation -> action; make a new one for each episode.
    """
    inner = getattr(env, "unwrapped", env)
    if not isinstance(inner, ContourTraceEnv) or inner.discrete:
        raise UsageError("reference_policy needs a ContourTraceEnv with the continuous action space")
    if algorithm not in POLICIES:
        raise UsageError(f"unknown reference policy {algorithm!r}; valid: {', '.join(POLICIES)}")
    return _PaperRules(inner, anticipate_corners=algorithm == "improved")


class _PaperRules:
    """The paper's hold/step/bisect rules on the observation's force (see the module doc)."""

    def __init__(self, env: ContourTraceEnv, *, anticipate_corners: bool) -> None:
        c = env.config
        self.f_contact, self.f_low, self.f_jam = c.f_contact_min_n, c.f_band_low_n, c.f_jam_n
        self.dr, self.band_step = c.step_m, c.band_step_m
        self.max_corrections = c.max_band_corrections
        self.scale = env.max_step_m
        self.anticipate = anticipate_corners
        self.toward = np.zeros(2)
        self.corrections = 0
        self.halvings = 0
        self.last_dir = np.zeros(2)
        self.turn = 0.0

    def __call__(self, observation: np.ndarray) -> np.ndarray:
        f_xy = np.asarray(observation[:2], dtype=float)
        magnitude = float(np.hypot(*f_xy))
        if magnitude <= self.f_contact:
            return self._action(self._regain())
        toward = f_xy / magnitude
        if self.toward.any():
            self.turn = 0.7 * self.turn + 0.3 * abs(float(self.toward[0] * toward[1] - self.toward[1] * toward[0]))
        self.toward, self.halvings = toward, 0
        if not self.f_low < magnitude < self.f_jam and self.corrections < self.max_corrections:
            self.corrections += 1
            return self._action((1.0 if magnitude <= self.f_low else -1.0) * self.band_step * toward)
        self.corrections = 0
        return self._action(self._step_length() * right_angle(toward))

    def _regain(self) -> np.ndarray:
        if not self.toward.any():
            return np.zeros(2)
        self.halvings += 1
        last = self.last_dir if self.last_dir.any() else right_angle(self.toward)
        return self.dr * bisect(last, self.toward, self.halvings)

    def _step_length(self) -> float:
        if not self.anticipate:
            return self.dr
        return self.dr * float(np.clip(1.0 - 6.0 * self.turn, 0.25, 1.0))

    def _action(self, d_xy: np.ndarray) -> np.ndarray:
        length = float(np.hypot(*d_xy))
        if length > 0 and self.halvings == 0:
            self.last_dir = d_xy / length
        return np.clip(d_xy / self.scale, -1.0, 1.0).astype(np.float32)
