# The pilot subject of Christou et al. (healthy male, 30 years, 80 kg).
# Knee muscles: Table I of the paper (identified at 25 Hz, 25 mA, biphasic).
# Height is not reported; we assume 1.80 m (the generic gait1018 model's stature, length scale 1).
# Hip muscles were stimulated only in the paper's simulation and are not in Table I: their FES
# parameters are the mean of Table I's four muscles (our documented default).
# `recruitment` (fraction of the model muscle's F_max recruited by surface FES at u_sat) and
# `pw_cap_us` (safety cap) are our assumptions. Units: µs, s; mu_min and beta dimensionless.
name: pilot
sex: male
age_years: 30
mass_kg: 80.0
height_m: 1.80
muscles:
  quadriceps_r: {joint: knee, direction: extensor, model_muscle: vasti,
                 u_thr_us: 100, u_sat_us: 700, t_fat_s: 57.01, t_rec_s: 59.87,
                 t_rise_s: 0.2071, t_fall_s: 0.1370, t_e_s: 0.0, mu_min: 0.07, beta: 0.0747,
                 recruitment: 0.15, pw_cap_us: 800}
  hamstrings_r: {joint: knee, direction: flexor, model_muscle: bifemsh,
                 u_thr_us: 250, u_sat_us: 600, t_fat_s: 64.34, t_rec_s: 65.27,
                 t_rise_s: 0.2440, t_fall_s: 0.0829, t_e_s: 0.06, mu_min: 0.13, beta: 0.1493,
                 recruitment: 0.8, pw_cap_us: 800}
  quadriceps_l: {joint: knee, direction: extensor, model_muscle: vasti,
                 u_thr_us: 200, u_sat_us: 600, t_fat_s: 36.05, t_rec_s: 69.56,
                 t_rise_s: 0.1428, t_fall_s: 0.2533, t_e_s: 0.0, mu_min: 0.17, beta: 0.2453,
                 recruitment: 0.15, pw_cap_us: 800}
  hamstrings_l: {joint: knee, direction: flexor, model_muscle: bifemsh,
                 u_thr_us: 250, u_sat_us: 550, t_fat_s: 44.58, t_rec_s: 105.19,
                 t_rise_s: 0.1963, t_fall_s: 0.1797, t_e_s: 0.002, mu_min: 0.14, beta: 0.2347,
                 recruitment: 0.8, pw_cap_us: 800}
  hip_flexor_r: &hip_flexor {joint: hip, direction: flexor, model_muscle: iliopsoas,
                 u_thr_us: 200, u_sat_us: 612.5, t_fat_s: 50.50, t_rec_s: 74.97,
                 t_rise_s: 0.1976, t_fall_s: 0.1632, t_e_s: 0.0155, mu_min: 0.1275, beta: 0.176,
                 recruitment: 0.25, pw_cap_us: 800}
  hip_extensor_r: &hip_extensor {joint: hip, direction: extensor, model_muscle: glut_max,
                 u_thr_us: 200, u_sat_us: 612.5, t_fat_s: 50.50, t_rec_s: 74.97,
                 t_rise_s: 0.1976, t_fall_s: 0.1632, t_e_s: 0.0155, mu_min: 0.1275, beta: 0.176,
                 recruitment: 0.25, pw_cap_us: 800}
  hip_flexor_l: *hip_flexor
  hip_extensor_l: *hip_extensor
