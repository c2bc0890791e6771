//! The air the rotors of `smqt sitl --physics ardupilot-json` push: the International Standard
//! Atmosphere's troposphere (ISO 2533; the U.S. Standard Atmosphere 1976 below 11 km).
//!
//! A rotor's thrust at a given speed scales with the air density, $T = \sigma\,T_0$ with
//! $\sigma = \rho(h)/\rho_0$ and $T_0$ the scenario's thrust at sea-level density
//! $\rho_0 = 1.225$ kg/m³. ArduCopter divides every motor output by its own estimate of $\sigma$
//! (from its barometer's pressure and temperature; `AP_Motors_Thrust_Linearization.cpp`
//! `get_compensation_gain`, `AP_MOTORS_DENSITY_COMP`), so a physics without it hands an
//! ArduCopter at altitude $h$ $1/\sigma(h)$ times the thrust it asked for: 5.8 % at ArduPilot's
//! default home (CMAC, 584 m).
//!
//! With a temperature lapse $L$ from sea level ($T = T_0 - L h$) and hydrostatic pressure,
//! $$ \sigma(h) = \left(1 - \frac{L h}{T_0}\right)^{\frac{g_0}{L R} - 1}, $$
//! $T_0$ = 288.15 K, $L$ = 0.0065 K/m, $g_0$ = 9.80665 m/s², $R$ = 287.053 J/(kg·K) (exponent
//! 4.2559); $h$ is the geopotential altitude $h = r_E z/(r_E + z)$ of the geometric altitude
//! $z$ (what a home's altitude is), $r_E$ = 6 356 766 m (1976's value): 1.4 m less at 3 km.

/// Sea-level temperature $T_0$ (K).
pub const T0_K: f64 = 288.15;
/// Temperature lapse rate $L$ (K/m).
pub const LAPSE_K_PER_M: f64 = 0.0065;
/// Standard gravity $g_0$ (m/s²).
pub const G0: f64 = 9.80665;
/// Specific gas constant of dry air $R$ (J/(kg·K)).
pub const R_AIR: f64 = 287.053;
/// The troposphere's top (m): the formula holds up to here.
pub const TROPOPAUSE_M: f64 = 11_000.0;
/// Lowest altitude accepted (m): below the Dead Sea shore (−430 m), with margin.
pub const LOWEST_M: f64 = -1_000.0;
/// The Earth radius of the geopotential altitude $r_E$ (m).
pub const EARTH_RADIUS_M: f64 = 6_356_766.0;

/// $\sigma(h) = \rho(h)/\rho_0$ (module doc) at geometric altitude `z_m` (m above mean sea
/// level, in [[`LOWEST_M`], [`TROPOPAUSE_M`]]; outside, the bound's value).
pub fn density_ratio(z_m: f64) -> f64 {
    let z = z_m.clamp(LOWEST_M, TROPOPAUSE_M);
    let h = EARTH_RADIUS_M * z / (EARTH_RADIUS_M + z);
    let exponent = G0 / (LAPSE_K_PER_M * R_AIR) - 1.0;
    (1.0 - LAPSE_K_PER_M * h / T0_K).powf(exponent)
}

/// Checks a home altitude (m) is one [`density_ratio`] models.
pub fn check_altitude(h_m: f64) -> Result<(), String> {
    if h_m.is_finite() && (LOWEST_M..=TROPOPAUSE_M).contains(&h_m) {
        Ok(())
    } else {
        Err(format!(
            "home altitude {h_m} m is outside the troposphere the physics models ({LOWEST_M} to {TROPOPAUSE_M} m)"
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Against the U.S. Standard Atmosphere 1976's density table (NOAA-S/T 76-1562, Table I;
    /// geometric altitude, ρ in kg/m³ to five figures, ρ₀ = 1.2250): the tolerance is the
    /// table's rounding, half a unit of its last figure over ρ₀ (4.1e-5). Without the
    /// geopotential altitude the 3-km entry is off by 1.0e-4.
    #[test]
    fn density_ratio_matches_the_standard_atmosphere_table() {
        for (h, rho) in [
            (0.0, 1.2250),
            (500.0, 1.1673),
            (1000.0, 1.1117),
            (2000.0, 1.0066),
            (3000.0, 0.90925),
        ] {
            let s = density_ratio(h);
            let want = rho / 1.2250;
            assert!(
                (s - want).abs() <= 0.5e-4 / 1.225 + 2e-5,
                "h {h} m: sigma {s:.6}, table {want:.6}"
            );
        }
        // ArduPilot's default home, CMAC at 584 m: 5.5 % less dense, so ArduCopter asks 1/σ
        assert!((density_ratio(584.0) - 0.9451).abs() < 1e-4);
        assert_eq!(density_ratio(20_000.0), density_ratio(TROPOPAUSE_M));
        assert!(check_altitude(584.0).is_ok());
        assert!(check_altitude(f64::NAN).is_err());
        assert!(check_altitude(12_000.0).is_err());
    }
}
