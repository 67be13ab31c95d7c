"""Self-calibration of the dead reckoning at the dock (Roy & Thrun 1999, online self-calibration).

Every time the dock fixes the pose, the robot sees how far its odometry had drifted since the
last fix: z = docked pose - odometry pose. The systematic part of that drift is linear in the
calibration residuals e = (e_l, e_r, e_b), the relative errors of the wheel radii and the wheel
base the odometry uses (`cye.envs.odometry`): z = J e + w, with J the sensitivity
`PoseUncertainty` propagates along the path and w the random part (slip), of covariance Q. A
dock fix is therefore a linear measurement of e (all of z, or some of its rows: the env uses
the heading alone), and a Kalman update estimates it:

    S = J P J^T + Q,   K = P J^T S^-1,   e_hat = K z,   P' = (I - K J) P (I - K J)^T + K Q K^T

with P the covariance of what is still unknown, starting at the calibration spec. The odometry
is corrected by e_hat (`Odometry.recalibrate`), so the residual has mean zero again and
covariance P'; `PoseUncertainty` takes P' in place of the spec, and the bound on the pose error
grows slower once the robot knows its wheels better. Lanes driven back and forth make J rich
enough to tell the radius mismatch (it bends straight runs) from the wheel-base error (it
scales turns).

A fix whose drift the model cannot explain (its Mahalanobis distance z^T S^-1 z beyond the
chi-square 99.9 % point, `GATES`: the wheels spun while the robot was wedged, or something
pushed it) is not used.
"""

from __future__ import annotations

import numpy as np

#: Chi-square 99.9 % points for 1, 2 and 3 degrees of freedom: beyond it a fix is an outlier.
GATES = {1: 10.83, 2: 13.82, 3: 16.27}


class OdometryCalibration:
    """Kalman estimate of the odometry's calibration residuals from dock fixes."""

    def __init__(self, radius_error: float, base_error: float) -> None:
        if radius_error < 0 or base_error < 0:
            raise ValueError(
                f"calibration std devs must be >= 0, got {radius_error}, {base_error}"
            )
        self.prior = np.diag([radius_error**2, radius_error**2, base_error**2])
        self.reset()

    def reset(self) -> None:
        """Forget what was learnt (a new episode: new residuals)."""
        self.P = self.prior.copy()
        self.updates = 0
        self.rejected = 0
        self.last_distance = 0.0  # z^T S^-1 z of the last fix

    def update(self, z: np.ndarray, J: np.ndarray, Q: np.ndarray) -> np.ndarray | None:
        """Fold one dock fix in: `z` (m,) = rows of docked pose - odometry pose (x, y,
        heading wrapped), `J` (m, 3) their sensitivity to the residuals and `Q` (m, m) the
        random part's covariance since the last fix. Returns the estimate e_hat (3,) to take
        out of the odometry, or None when the fix tells nothing (no travel) or is an outlier
        (beyond the chi-square 99.9 % point, `GATES`). Raises ValueError, changing nothing, for
        shapes that do not match or values that are not finite."""
        z = np.atleast_1d(np.asarray(z, dtype=float))
        J = np.atleast_2d(np.asarray(J, dtype=float))
        Q = np.atleast_2d(np.asarray(Q, dtype=float))
        m = len(z)
        if z.ndim != 1 or m not in GATES or J.shape != (m, 3) or Q.shape != (m, m):
            raise ValueError(
                f"a dock fix needs z (m,), J (m, 3) and Q (m, m) with m in 1..3, got shapes "
                f"{z.shape}, {J.shape}, {Q.shape}"
            )
        for name, value in (("z", z), ("J", J), ("Q", Q)):
            if not np.all(np.isfinite(value)):
                raise ValueError(f"a dock fix's {name} must be finite, got {value.tolist()}")
        S = J @ self.P @ J.T + Q
        if np.trace(S) < 1e-12:
            return None
        try:  # S^-1 [z, J P] in one solve
            solved = np.linalg.solve(S, np.column_stack([z, J @ self.P]))
        except np.linalg.LinAlgError:
            return None
        self.last_distance = float(z @ solved[:, 0])
        if self.last_distance > GATES[len(z)]:
            self.rejected += 1
            return None
        K = solved[:, 1:].T  # P J^T S^-1 (S and P are symmetric)
        I_KJ = np.eye(3) - K @ J  # K is (3, m)
        self.P = I_KJ @ self.P @ I_KJ.T + K @ Q @ K.T
        self.updates += 1
        return K @ z


__all__ = ["GATES", "OdometryCalibration"]
