"""Numbers printed in the source papers, typed once (for comparisons in tests and reports).

These are the papers' values, not spinlin's: never use them as model parameters.
"""

from __future__ import annotations

import numpy as np

__all__ = ["ZHANG2019_A_C", "ZHANG2019_EIG", "ZHANG2019_EIG_TEXT", "ZHANG2019_HOVER", "ZHANG2019_MEASURED_HOVER",
           "BERNARDES2023_TABLE3", "BERNARDES2023_SIM2"]

#: Zhang2019 (56), typed exactly as printed (row 3 starts with "-0"); states (58):
#: s_x, s_y, s_z, v_x, v_y, v_z, phi, theta, p, q, r, f_P.
ZHANG2019_A_C = np.array([
    [0, 25.65, 0, 1, 0, 0, 0, 0, 0, 0, 0, 0],
    [-25.65, 0, 0, 0, 1, 0, 0, 0, 0, 0, -0.004, 0],
    [-0.0, 0, 0, 0, 0, 1, 0, 0, 0, 0.004, 0, 0],
    [0, 0, 0, 0, 25.65, 0, 0, 9.81, 0, 0, 0.11, -1.30],
    [0, 0, 0, -25.65, 0, 0, -9.81, 0, 0, 0, 0, 0],
    [0, 0, 0, 0, 0, 0, 0, 0, -0.11, 0, 0, 4.63],
    [0, 0, 0, 0, 0, 0, 0, 25.65, 1, 0, 0, 0],
    [0, 0, 0, 0, 0, 0, -25.65, 0, 0, 1, 0, 0],
    [0, 0, 0, 0, 0, 0, 0, 0, -3.41, -16.64, 1.48, -8.95],
    [0, 0, 0, 0, 0, 0, 0, 0, 19.89, 0.64, 10.94, -66.19],
    [0, 0, 0, 0, 0, 0, 0, 0, 0.04, -6.78, -0.53, 3.22],
    [0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, -13.33],
], dtype=float)
ZHANG2019_A_C.setflags(write=False)

#: Zhang2019 Sec. 6, eigenvalues of A_c as printed after (58).
ZHANG2019_EIG_TEXT = "{±25.6i, 0, −0.9 ± 20.0i, −1.6, −13.3}"
ZHANG2019_EIG = np.array([25.6j, -25.6j, 0.0, -0.9 + 20.0j, -0.9 - 20.0j, -1.6, -13.3])

#: Zhang2019 (59)-(61).  (59) prints "v_x^C = 0.11"; by (25) v_x^C = 0, the value is v_y^C.
ZHANG2019_HOVER = {"omega_B": [6.62, -2.04, 24.69], "thrust": 2.12, "s_x_C": 0.0043, "v_y_C": 0.11}

#: Zhang2019 (62)-(63): the hover measured in flight (Sec. 7.1, take-off of Fig. 8), printed to
#: 0.1 rad/s and 0.01 N (``resolution``: half a unit of the last printed digit).  (62) names no frame;
#: it is compared with (60), i.e. read as body rates in B.
ZHANG2019_MEASURED_HOVER = {"omega_B": [6.9, -1.2, 24.8], "thrust": 2.12,
                            "resolution": {"omega_B": 0.05, "thrust": 0.005}}

#: Bernardes2023 Table 3 (= thesis Table 9.3): goal (theta_1, theta_2) [deg] in sequence (theta_2 polar angle).
BERNARDES2023_TABLE3 = ((45.0, 0.0), (45.0, 90.0), (45.0, 180.0), (45.0, -90.0), (45.0, 0.0))

#: Bernardes2023 Sec. 7.3 (Sim 2): random torques "of up to 0.09 N m" per body axis [N m] and impulses
#: "up to 26 N m" about an axis in the body xy-plane [N m].
BERNARDES2023_SIM2 = {"torque_max": 0.09, "impulse_max": 26.0}
