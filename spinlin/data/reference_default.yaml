# The public Bernardes2023 reference simulator's parameters/default.yaml
# (github.com/evbernardes/monospinner_simulator, commit 094f8144), with the two changes under which
# spinlin/data/bernardes_code_tilt45.csv was produced (shared/reference/README.md):
#   DT 0.002 -> 0.0001 s and tmax 15 -> 4 s.  Every other value is the file's.
# Keys and their meaning: spinlin.model.reference_yaml (KEYS).  Run it with
#   spinlin simulate --reference-yaml spinlin/data/reference_default.yaml
# Note: PyYAML reads 1e-4 (no decimal point) as a string; write 0.0001 or 1.0e-4.

# three bodies: main body, battery (at -hs e_z), propeller (at +hp e_z)  [kg], [m]
mb: 0.210018
mp: 0.006719
ms: 0.200685
hp: 0.083
hs: 0.145
g: 9.81

# time [s]; samples arange(0, tmax + DT, DT), bounded by Nmin / Nmax
DT: 0.0001
Nmin: 1000
Nmax: null
tmax: 4
progress_warning_percentage: 5

# inertias [kg m^2]: main body, propeller (J_pd = (Jpx + Jpy)/2), battery; Jring* are not read
Jbx: 0.0010026
Jby: 0.0010026
Jbz: 0.0001831
Jpx: 0.0
Jpy: 1.05e-05
Jpz: 0.0001061
Jsx: 0.0001794
Jsy: 3.87e-05
Jsz: 0.0001928
Jringx: 0.00249
Jringy: 0.00239
Jringz: 0.00497

# drag K = ktau (1/angvelz_ratio + 1)^2 diag(angvelxy_coef, angvelxy_coef, 1); drag_linear is not read
angvelxy_coef: 15
angvelz_ratio: 0.02
drag_linear: 0

# rotor: thrust kf Omega^2 [N s^2], torque ktau Omega^2 [N m s^2]
kf: 5.24e-06
ktau: 1.08e-08

# MNV as coded: w_r = diag(P) m g R^T (m x m_bar) / (m . m_bar)^order, rate PID
order: 1
P:
- 1.0
- 1.0
- 1.0
Kp: 0.5
Kd: 0.0
Ki: 0.0
window: 0
rotvel_ratio: 1.0
rotvel_diff_lim:
- 0.8
- 1.2
alpha_lim_deg:
- 0
- 30

# initial state: ZYZ attitude [deg], main-body origin [m]; the simulator starts at 0.3 angvelz_ratio
# Omega_h about body z whatever spin_percentage says
init_orientation_zyz_deg:
- 0
- 45
- 0
init_position:
- 0
- 0
- 0
spin_percentage: 0.3

# goal: tilt alpha from z_E and its azimuth beta [deg] (lists: one goal per equal part of the run)
alpha_deg: 0
beta_deg: 0

# spin-angle measurement drift
drift_angle_init_deg: 0
drift_flip: true
drift_rate_rads: 0

# noise [torque N m, force N] / [rate rad/s, quaternion]: all off
noise_impulses:
- 0
- 0
noise_measures:
- 0
- 0
noise_random:
- 0
- 0
number_impulses: 0
