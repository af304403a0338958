//! The learning parameters of equations 1-3: C, β, γ, N and δ.

use crate::error::{Error, Result};

/// Parameters of selection, regression and practice (Sections II-A and III of the paper).
///
/// The defaults are the paper's values for its hardware study: C = 0, β = 1000, γ = 0.1, N = 3,
/// δ = 10. δ and β were tuned with distances built from centimetres, cm/s and degrees and with
/// rewards in centimetres and seconds; feed queries and rewards in those units or retune them.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Params {
    /// C: the initial Q value of every (state, point) pair, and the Q value at which the scale
    /// factor of equation 2 is 1.
    pub initial_q: f64,
    /// β > 0: how strongly Q changes the distance in equation 2 (larger = weaker).
    pub beta: f64,
    /// γ ∈ [0, 1]: the discount rate of equation 3.
    pub gamma: f64,
    /// N ≥ 1: how many points of the selected primitive enter the kernel regression (equation 1).
    pub neighbours: usize,
    /// δ > 0: the kernel width in K(d) = exp(−d²/δ).
    pub delta: f64,
}

impl Default for Params {
    fn default() -> Self {
        Self {
            initial_q: 0.0,
            beta: 1000.0,
            gamma: 0.1,
            neighbours: 3,
            delta: 10.0,
        }
    }
}

impl Params {
    /// Checks every parameter; the error names the first one out of range.
    pub fn validate(&self) -> Result<()> {
        fn bad(name: &'static str, value: impl ToString, reason: &'static str) -> Result<()> {
            Err(Error::InvalidParameter {
                name,
                value: value.to_string(),
                reason,
            })
        }
        if !self.initial_q.is_finite() {
            return bad("initial_q", self.initial_q, "C must be finite");
        }
        if !(self.beta.is_finite() && self.beta > 0.0) {
            return bad("beta", self.beta, "β must be finite and > 0");
        }
        if !(0.0..=1.0).contains(&self.gamma) {
            return bad("gamma", self.gamma, "γ must lie in [0, 1]");
        }
        if self.neighbours == 0 {
            return bad("neighbours", self.neighbours, "N must be ≥ 1");
        }
        if self.neighbours > crate::MAX_NEIGHBOURS {
            return bad(
                "neighbours",
                self.neighbours,
                "N must be ≤ MAX_NEIGHBOURS (64)",
            );
        }
        if !(self.delta.is_finite() && self.delta > 0.0) {
            return bad("delta", self.delta, "δ must be finite and > 0");
        }
        Ok(())
    }

    /// The kernel of equation 1, K(d) = exp(−d²/δ), taking d² (what the search computes).
    pub fn kernel_of_squared(&self, d2: f64) -> f64 {
        exp_or_underflow(-d2 / self.delta)
    }

    /// The scale factor of equation 2, exp((C − Q)/β), for a Q value.
    ///
    /// The exponent is clamped to ±[`crate::SCALE_EXPONENT_LIMIT`] so that no finite Q value can
    /// make a scaled distance infinite times zero (NaN); inside that range this is exactly eq. 2.
    pub fn scale_factor(&self, q: f64) -> f64 {
        let e = (self.initial_q - q) / self.beta;
        e.clamp(-crate::SCALE_EXPONENT_LIMIT, crate::SCALE_EXPONENT_LIMIT)
            .exp()
    }
}

/// `x.exp()`, with the zero of an underflow returned without the call: below −746 every
/// exponential rounds to +0 (e⁻⁷⁴⁶ is 0.42 of half the least subnormal), and the C library
/// takes its slow path there (it raises the underflow flag and sets `errno`), which a kernel
/// value of a far or punished neighbour hits on every decision. NaN still goes to `exp`.
#[inline]
pub(crate) fn exp_or_underflow(x: f64) -> f64 {
    if x < -746.0 { 0.0 } else { x.exp() }
}

#[cfg(test)]
mod tests {
    use super::exp_or_underflow;

    #[test]
    fn the_underflow_shortcut_gives_what_exp_gives() {
        // Across the threshold, from where exp is still normal to far below its last subnormal.
        let mut x = -700.0f64;
        while x > -800.0 {
            assert_eq!(exp_or_underflow(x).to_bits(), x.exp().to_bits(), "x = {x}");
            x -= 0.0137;
        }
        for x in [
            -746.0,
            f64::from_bits((-746.0f64).to_bits() + 1),
            -1e300,
            f64::NEG_INFINITY,
            0.0,
            -0.0,
        ] {
            assert_eq!(exp_or_underflow(x).to_bits(), x.exp().to_bits(), "x = {x}");
        }
        assert!(exp_or_underflow(f64::NAN).is_nan());
    }
}
