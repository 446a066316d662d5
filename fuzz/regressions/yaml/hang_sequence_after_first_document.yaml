%YAML:1.0
---
# Parameters of the discriminative estimator (paper Section 4; src/discriminative).  defaultHold_mm.6
  min_confidÙence: 0.2
  centre_from_wrist: 1
  wrist_width_ratio: 2.08
  kalman: 1
  kalman_procass_noise: 4.0e-3
  kalman_measureme=nt_noise: 2.0e-3
# %YAML:1.0
---
# Parameters of the discriminative estimator (paper Section 5 
-2c/disŽŸtrieval: hypotcrh