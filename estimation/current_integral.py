"""The paper's method 2: angle from the integrated voltage equation, then differentiated.

Integrating ``L di/dt + R i = V - K w`` from the first sample t_1 to t_k gives the angle

    theta[k] = (1/K) [ int V dt - L (i[k] - i[1]) - R int i dt ]

with both integrals formed by the trapezoidal rule over the ticks,
``S[k] = S[k-1] + T (x[k] + x[k-1]) / 2``. The speed is the backward difference
``(theta[k] - theta[k-1]) / T``, low-passed like method 1.

Drift: a wrong R, a current-sensor offset or a voltage offset makes ``theta`` drift at
``(dR i_mean + V_offset) / K`` rad/s, without bound (a DC motor's angle is unbounded). The
speed is a difference of ``theta``, so the drift shows in it as a constant bias, the same
bias method 1 has, and does not grow with time. The running integrals are kept in float64:
after an hour at 24 V the sum is about 9e4 V s, whose rounding (1e-11 V s) is far below one
tick's increment. :attr:`CurrentIntegral.angle_rad` exposes the drifting angle itself.

In discrete time, this method equals method 1 applied to the two-sample averages of V and
i: the same model with half a tick more delay and a little less noise.
"""

from __future__ import annotations

from estimation.base import Estimator, EstimatorSetup
from estimation.current_model import CurrentModelParams
from estimation.filters import LowPass
from estimation.sample import Sample

__all__ = ["CurrentIntegral"]


class CurrentIntegral(Estimator):
    """Method 2, ``theta = (1/K)[int V - L i - R int i]`` then differentiated."""

    name = "current-integral"
    Params = CurrentModelParams

    def __init__(self, setup: EstimatorSetup, params: CurrentModelParams | None = None) -> None:
        super().__init__(setup)
        self.params = params or CurrentModelParams()
        p = self.params
        self._filter = LowPass(p.cutoff_Hz, setup.dt_s, p.order) if p.filtered else None
        self._half_T = 0.5 * setup.dt_s
        self._inv_T = 1.0 / setup.dt_s
        self._R = setup.resistance_ohm
        self._L = setup.inductance_H
        self._inv_K = 1.0 / setup.torque_constant_NmA
        self.reset()

    def reset(self) -> None:
        self._int_V = 0.0
        self._int_i = 0.0
        self._i_first = 0.0
        self._i_prev = 0.0
        self._V_prev = 0.0
        self._theta = 0.0
        self._started = False
        if self._filter is not None:
            self._filter.reset()

    @property
    def angle_rad(self) -> float:
        """The method's angle estimate relative to the first sample, in rad (it drifts)."""
        return self._theta

    def update(self, sample: Sample) -> float:
        i = sample.current_A
        v = sample.voltage_V
        if self._started:
            # S_V[k] = S_V[k-1] + T (V[k] + V[k-1]) / 2, the same for S_i
            self._int_V += self._half_T * (v + self._V_prev)
            self._int_i += self._half_T * (i + self._i_prev)
        else:
            self._i_first = i
            self._started = True
        self._V_prev = v
        self._i_prev = i
        theta_prev = self._theta
        # theta[k] = (1/K) [S_V[k] - L (i[k] - i[1]) - R S_i[k]]
        self._theta = (self._int_V - self._L * (i - self._i_first) - self._R * self._int_i) * self._inv_K
        # w[k] = (theta[k] - theta[k-1]) / T
        w = (self._theta - theta_prev) * self._inv_T
        return w if self._filter is None else self._filter.step(w)
