"""Region of attraction (ROA) of the saturated LQR closed loop.

Two estimates of the set of initial deviations from hover from which the LQR closed loop with
input saturation returns to hover:

1. **LMI certificate** (:mod:`.lmi`: :func:`lmi_roa`, :func:`design_roa`): an ellipsoid
   ``E(P) = {x : x^T P x <= 1}`` that is contractively invariant for the *linearised* plant
   with a symmetric box saturation, ``x' = A x + B sat(-K x)``, ``|u_i| <= u_max_i``.  Method of
   Hu & Lin (2001), *Control Systems with Actuator Saturation*, Thm 7.1.2 (the auxiliary-feedback
   form of the generalized sector condition of Tarbouriech et al. (2011), Sec. 3): with
   ``Q = P^{-1}`` and ``Y = H Q``, for every vertex ``D_i`` of the ``2^m`` diagonal 0/1 matrices

   .. math:: \\mathrm{sym}(A Q + B(-D_i K Q - (I - D_i) Y)) \\preceq -2 \\varepsilon Q

   (``sym(M) = M + M^T``; the margin ``eps`` [1/s] makes ``V = x^T P x`` decay at least like
   ``exp(-2 eps t)``), and ``E(P)`` inside the linear region of ``H``,
   ``[[u_max_j^2, y_j], [y_j^T, Q]] >= 0`` (``y_j`` row ``j`` of ``Y``).  Inside ``E(P)``,
   ``sat(-K x)`` lies in the convex hull of ``-D_i K x - (I - D_i) H x``, hence the decay.
   Solved with cvxpy (CLARABEL, SCS fallback) in scaled coordinates ``x = S z``,
   ``u = U w`` (``S = diag(scales)``, ``U = diag(u_max)``).
2. **Empirical ROA** (:mod:`.empirical`: :func:`empirical_radii`): along unit directions ``d`` of the scaled
   deviation space, the largest radius ``r`` such that the *nonlinear* closed loop
   (:func:`spinlin.sim.simulation.simulate`, real actuator limits) started at hover ``+ S r d``
   converges; a geometric grid of radii in one batch, then batched bisection rounds.

Plus the helpers of the hand-launch study (:mod:`.launch`, Zhang2019 Sec. 7.2): launch states and a fixed-step
RK4 of the saturated linear loop (settling times and Wilson intervals come from
:func:`spinlin.studies.benchmark.settling_time` and :func:`spinlin.studies.stats.proportion`).

The input box, state scales and caps are in :mod:`.inputs`.  The submodules' public names are
the package's (imported here).  Numeric only (no matplotlib); figures are in
:mod:`spinlin.report.plotting_roa`.
"""

from .empirical import (ConvergenceCriterion, EmpiricalROA, cl_tilt, converges, deviation_to_state, direction_caps,
                        empirical_radii, random_directions, state_to_deviation)
from .inputs import (DEFAULT_SPEED, DEFAULT_SPIN_FRACTION, DEFAULT_TILT_DEG, InputBox, ROAInputError, StateBox,
                     default_caps, default_scales, input_box, state_box)
from .launch import hand_launch_deviation, simulate_saturated_linear
from .lmi import DECAY_FRACTION, EllipsoidROA, decay_margin, design_roa, lmi_roa

__all__ = [
    "ROAInputError",
    "InputBox",
    "EllipsoidROA",
    "ConvergenceCriterion",
    "EmpiricalROA",
    "input_box",
    "default_scales",
    "default_caps",
    "lmi_roa",
    "design_roa",
    "decay_margin",
    "DECAY_FRACTION",
    "StateBox",
    "state_box",
    "DEFAULT_TILT_DEG",
    "DEFAULT_SPIN_FRACTION",
    "DEFAULT_SPEED",
    "simulate_saturated_linear",
    "deviation_to_state",
    "state_to_deviation",
    "converges",
    "direction_caps",
    "empirical_radii",
    "random_directions",
    "hand_launch_deviation",
    "cl_tilt",
]

