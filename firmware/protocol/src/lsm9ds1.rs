//! LSM9DS1 sensitivities (datasheet DocID025715, table 3) for the ranges the device reports.

/// Standard gravity, m/s² per g.
pub const G: f64 = 9.80665;

/// Accelerometer sensitivity in m/s² per count, or `None` for a range the sensor lacks.
pub fn acc_mps2_per_count(range_g: u8) -> Option<f64> {
    let mg = match range_g {
        2 => 0.061,
        4 => 0.122,
        8 => 0.244,
        16 => 0.732,
        _ => return None,
    };
    Some(mg * 1e-3 * G)
}

/// Gyroscope sensitivity in rad/s per count.
pub fn gyr_radps_per_count(range_dps: u16) -> Option<f64> {
    let mdps = match range_dps {
        245 => 8.75,
        500 => 17.50,
        2000 => 70.0,
        _ => return None,
    };
    Some((mdps * 1e-3_f64).to_radians())
}

/// Magnetometer sensitivity in µT per count (1 gauss = 100 µT).
pub fn mag_ut_per_count(range_gauss: u8) -> Option<f64> {
    let mgauss = match range_gauss {
        4 => 0.14,
        8 => 0.29,
        12 => 0.43,
        16 => 0.58,
        _ => return None,
    };
    Some(mgauss * 1e-3 * 100.0)
}

/// Die temperature in °C from OUT_TEMP counts (16 counts/°C, 0 = 25 °C).
pub fn temperature_c(counts: i16) -> f64 {
    25.0 + counts as f64 / 16.0
}
