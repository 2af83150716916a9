"""Numbers published in the paper (see docs/model.md section 5), as reference data.

Units as printed in the paper: degrees, rad/s, milliseconds, percent.
No experimental time series is public: only these scalars.
"""

from __future__ import annotations

# Sec. IV-B: margins of the linear model (pitch and yaw share them: the model is axisymmetric)
MARGINS = {
    "pitch": {"pm_deg": 16.9, "wc_rad_s": 3.87, "gm_db": 0.807, "dm_ms": 76.8},
    "yaw": {"pm_deg": 16.9, "wc_rad_s": 3.87, "gm_db": 0.807, "dm_ms": 76.8},
    "roll": {"pm_deg": 2.21, "wc_rad_s": 4.63, "gm_db": None, "dm_ms": 8.34},
}

# Sec. V-A: steady roll rate of the model at 10 deg average deflection [deg/s]
ROLL_RATE_AT_10DEG_DEG_S = 1200.0
# Sec. V-A: the pitch/yaw command is held 13 s, "the settling time expected" [s]
PITCH_SETTLING_S = 13.0
# Sec. III: identified coefficients and linear range
FIN_LIFT_SLOPE_PER_RAD = 3.261
BODY_LIFT_SLOPE_PER_RAD = 0.726
BODY_AXIAL_CD0 = 0.5
LINEAR_RANGE_DEG = 30.0
# Eq. (13): fin centres of pressure [m]
FIN_X_CP_M = -0.62
FIN_R_CP_M = 0.11
# Sec. V-A: rig observations
ROLL_STICTION_AVG_DEFLECTION_DEG = 15.0  # roll stopped below this average deflection
IMU_GYRO_RANGE_DEG_S = 2000.0

# Eq. (47): experiment inputs [deg] and hold time
EXPERIMENT_INPUTS_DEG = {
    "pitch": (8.0, 0.0, -8.0, 0.0),
    "yaw": (0.0, 8.0, 0.0, -8.0),
    "roll": (-20.0, -20.0, -20.0, -20.0),
}

# Sec. V-B: experiment vs model (Table 1 is missing from the text; these are quoted)
EXPERIMENT = {
    "pitch": {"y_p": 12.5, "e_p": 4.9, "e_m": 1.4, "fit_mean": 86.3, "fit_low": 61.2,
              "unit": "deg"},
    "yaw": {"y_p": 9.8, "e_p": 6.8, "e_m": 1.8, "fit_mean": 76.9, "fit_low": 30.4,
            "unit": "deg"},
    "roll": {"y_p": 1483.0, "e_p": 1343.6, "e_m": None, "fit_mean": 68.0, "fit_low": 9.4,
             "unit": "deg/s"},
}
ROLL_HALF_TURN_S = 0.6  # the rig turned 180 deg in about 0.6 s
ROLL_PEAK_ERROR_0_TO_0_6_S_DEG = 37.7
AVERAGE_FIT_PCT = 77.0
AVERAGE_FIT_WITHOUT_ROLL_PCT = 81.6
