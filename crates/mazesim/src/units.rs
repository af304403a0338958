//! Conversions between SI (used everywhere inside the code) and the units the paper and its users read.
//!
//! The paper reports distances in centimetres, speeds in cm/s and board angles in degrees; its
//! learning parameters were tuned in those units. Every conversion goes through this module.

/// Standard gravity, m/s².
pub const G: f64 = 9.80665;

/// Metres per centimetre.
pub const M_PER_CM: f64 = 0.01;

/// Metres to centimetres.
#[inline]
pub fn m_to_cm(m: f64) -> f64 {
    m / M_PER_CM
}

/// Centimetres to metres.
#[inline]
pub fn cm_to_m(cm: f64) -> f64 {
    cm * M_PER_CM
}

/// Radians to degrees.
#[inline]
pub fn rad_to_deg(rad: f64) -> f64 {
    rad.to_degrees()
}

/// Degrees to radians.
#[inline]
pub fn deg_to_rad(deg: f64) -> f64 {
    deg.to_radians()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trips() {
        assert!((cm_to_m(m_to_cm(0.276)) - 0.276).abs() < 1e-15);
        assert!((rad_to_deg(deg_to_rad(10.0)) - 10.0).abs() < 1e-12);
        assert!((m_to_cm(0.063) - 6.3).abs() < 1e-12);
    }
}
