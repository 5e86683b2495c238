"""The mean-shift likelihood ratio of an autocorrelated estimate, through an online AR(2) model.

The KF's sigma_hat is strongly autocorrelated (lag-1 autocorrelation 0.95-0.98 across the wind
envelope): a CUSUM on it directly sees one slow excursion as many independent pieces of
evidence. Fault-free, its deviation from the nominal e(k) = sigma_hat(k) - nominal is well
described by an autoregression of order 2 (measured on 2 h: residual autocorrelations <= 0.04 at
the default wind, with rotor averaging 0 and with turbulence intensity 0.2; order 4 or 8 gives
the same residual variance):

    e(k) = a1 e(k-1) + a2 e(k-2) + r(k),    r ~ (0, s^2)  white.

A gain fault moves the mean of sigma_hat by -shift; in the AR model a mean m enters as
e(k) - m = a1 (e(k-1) - m) + a2 (e(k-2) - m) + r(k), so the residual's mean becomes
-shift (1 - a1 - a2). The per-sample log-likelihood ratio "mean -shift" vs "mean 0" of the
Gaussian residual is (Basseville & Nikiforov, section 2.2 / 8.2, a mean change in an AR model)

    l(k) = -b w(k) - b^2 / 2,    w = r / s,    b = shift (1 - a1 - a2) / s,

with w clipped to +-``clip`` (bounded influence: the residuals have heavy tails, kurtosis ~7.7).
a1, a2 are estimated by recursive least squares with forgetting (memory ``memory`` samples),
s^2 by an exponentially weighted mean of the clipped squared residuals; :meth:`learn` is called
only for samples that the adaptive CUSUM (:mod:`hawt_fdi_common.adaptive_cusum`) commits as
fault-free. The prior (a1, a2, s) is the default point's fit; it is forgotten within ``memory``.

Example: an AR(2) sequence is whitened to unit variance:
    >>> import numpy as np
    >>> rng = np.random.default_rng(0)
    >>> wh = ARWhitener(shift=0.3, nominal=0.0, memory=20_000, clip=4.0)
    >>> e1 = e2 = 0.0
    >>> w = []
    >>> for _ in range(20_000):
    ...     e = 1.2 * e1 - 0.3 * e2 + rng.normal(0.0, 0.01)
    ...     wk, item = wh.statistic(e)
    ...     wh.learn(item)
    ...     w.append(wk)
    ...     e2, e1 = e1, e
    >>> [round(a, 2) for a in wh.coefficients], round(float(np.std(w[10_000:])), 1)
    ([1.2, -0.3], 1.0)
"""

from __future__ import annotations

import math

# prior AR(2) model of sigma_hat - 1 (KF, default scenario, 2 h fault-free fit)
PRIOR_A = (0.89, 0.09)
PRIOR_SD = 6.2e-3
PRIOR_P = 0.2  # RLS prior covariance of (a1, a2): worth ~10 min of default-point data
MIN_PERSISTENCE = 1e-3  # floor of 1 - a1 - a2 (a unit root would hide any mean shift)


class ARWhitener:
    """Online AR(2) whitening of ``estimate - nominal`` and its mean-shift LLR (module doc)."""

    def __init__(self, *, shift: float, nominal: float, memory: int, clip: float) -> None:
        self.shift = float(shift)
        self.nominal = float(nominal)
        self.forget = 1.0 - 1.0 / float(memory)
        self.clip = float(clip)
        self.a1, self.a2 = PRIOR_A
        self.p11, self.p12, self.p22 = PRIOR_P, 0.0, PRIOR_P
        self.var = PRIOR_SD**2
        self.e1 = self.e2 = 0.0  # e(k-1), e(k-2)
        self.last_w = 0.0
        self.b = self.shift * (1.0 - self.a1 - self.a2) / PRIOR_SD

    @property
    def coefficients(self) -> tuple[float, float]:
        """(a1, a2)."""
        return self.a1, self.a2

    def statistic(self, estimate: float) -> tuple[float, tuple[float, float, float]]:
        """The whitened residual w(k) of this sample (l = -b w - b^2/2, b in :attr:`b`) and the
        item (e, e(k-1), e(k-2)) to :meth:`learn`."""
        e = estimate - self.nominal
        item = (e, self.e1, self.e2)
        self.e2, self.e1 = self.e1, e
        sd = math.sqrt(self.var)
        r = e - self.a1 * item[1] - self.a2 * item[2]
        w = min(max(r / sd, -self.clip), self.clip)
        b = self.shift * max(1.0 - self.a1 - self.a2, MIN_PERSISTENCE) / sd
        self.last_w, self.b = w, b
        return w, item

    def learn(self, item: tuple[float, float, float]) -> None:
        """One RLS step with forgetting on the fault-free sample ``item`` = (e, e(k-1), e(k-2))."""
        e, x1, x2 = item
        r = e - self.a1 * x1 - self.a2 * x2
        sd = math.sqrt(self.var)
        rc = min(max(r, -self.clip * sd), self.clip * sd)
        # gain k = P x / (lambda + x' P x); P = (P - k x' P) / lambda
        px1 = self.p11 * x1 + self.p12 * x2
        px2 = self.p12 * x1 + self.p22 * x2
        den = self.forget + x1 * px1 + x2 * px2
        k1, k2 = px1 / den, px2 / den
        self.a1 += k1 * rc
        self.a2 += k2 * rc
        f = self.forget
        self.p11 = (self.p11 - k1 * px1) / f
        self.p12 = (self.p12 - k1 * px2) / f
        self.p22 = (self.p22 - k2 * px2) / f
        self.var = f * self.var + (1.0 - f) * rc * rc
