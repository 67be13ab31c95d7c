"""Bump detection as on the real Cye, which had no bumper switch: a wheel whose speed drops
suddenly while its motor pushes hard has hit something (Batavia & Nourbakhsh 2000).

Fed at the control rate with each wheel's commanded speed, measured speed and motor effort
(MuJoCo jointvel and actuatorfrc sensors). A bump is declared when, on either wheel, the
measured speed falls below `drop_ratio` of the command while the effort is above
`effort_ratio` of the torque limit, for `hold` consecutive updates. Accelerating from rest
also means high effort and low speed, so a wheel must first have been tracking its command
(within `track_ratio`) before a drop counts; a wheel that never gets going while pushing
at the limit for `stall_time` seconds counts too (starting against a wall).
"""

from __future__ import annotations


class BumpDetector:
    """Detects collisions from wheel speed drops under high motor effort."""

    def __init__(
        self,
        torque_limit: float,
        min_command: float = 1.5,
        drop_ratio: float = 0.5,
        effort_ratio: float = 0.8,
        track_ratio: float = 0.75,
        hold: int = 2,
        stall_time: float = 0.4,
    ) -> None:
        self.torque_limit = torque_limit
        self.min_command = min_command
        self.drop_ratio = drop_ratio
        self.effort_ratio = effort_ratio
        self.track_ratio = track_ratio
        self.hold = hold
        self.stall_time = stall_time
        self.reset()

    def reset(self) -> None:
        """Forget all history (new episode, or after the controller has reacted)."""
        self._tracking = [False, False]
        self._count = [0, 0]
        self._stall = [0.0, 0.0]

    def update(
        self,
        commands: tuple[float, float],
        speeds: tuple[float, float],
        efforts: tuple[float, float],
        dt: float,
    ) -> bool:
        """Feed one control period; True when a bump is detected on this update."""
        bumped = False
        for k in (0, 1):
            u = commands[k]
            if -self.min_command < u < self.min_command:  # hot path: standing or creeping
                if self._tracking[k] or self._count[k] or self._stall[k]:
                    self._tracking[k], self._count[k], self._stall[k] = False, 0, 0.0
                continue
            w = speeds[k]
            ratio = w / u  # > 0 when the wheel turns the commanded way
            if ratio >= self.track_ratio:
                self._tracking[k], self._count[k], self._stall[k] = True, 0, 0.0
                continue
            e = efforts[k]
            pushing = e * u > 0 and abs(e) >= self.effort_ratio * self.torque_limit
            if pushing and ratio < self.drop_ratio:
                self._count[k] += 1
                self._stall[k] += dt
                if (self._tracking[k] and self._count[k] >= self.hold) or (
                    self._stall[k] >= self.stall_time
                ):
                    bumped = True
            else:
                self._count[k] = 0
        if bumped:
            self.reset()
        return bumped
