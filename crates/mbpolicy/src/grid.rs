//! A configurable grid that discretises a continuous state into a [`StateKey`].

use crate::error::{Error, Result, check_finite, check_len};
use crate::qtable::StateKey;

/// One axis of the grid: `cells` cells of equal width covering `[lower, upper)`.
///
/// Values below `lower` fall into the first cell and values at or above `upper` into the last:
/// the grid is clamped, so every finite state has a key.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct GridAxis {
    /// Lower edge of the first cell.
    pub lower: f64,
    /// Upper edge of the last cell.
    pub upper: f64,
    /// Number of cells (≥ 1).
    pub cells: u32,
}

impl GridAxis {
    /// An axis of `cells` cells over `[lower, upper)`.
    pub fn new(lower: f64, upper: f64, cells: u32) -> Self {
        Self {
            lower,
            upper,
            cells,
        }
    }

    /// An axis from `lower` with cells of exactly `width`, as many as needed to reach `upper`
    /// (the upper edge moves up to `lower + cells · width`).
    pub fn with_width(lower: f64, upper: f64, width: f64) -> Result<Self> {
        if !(width.is_finite() && width > 0.0) {
            return Err(Error::InvalidParameter {
                name: "width",
                value: width.to_string(),
                reason: "a cell width must be finite and > 0",
            });
        }
        let n = ((upper - lower) / width).ceil();
        if !(n.is_finite() && n >= 1.0 && n <= u32::MAX as f64) {
            return Err(Error::InvalidParameter {
                name: "width",
                value: width.to_string(),
                reason: "the axis must hold between 1 and 2^32 − 1 cells of this width",
            });
        }
        Ok(Self::new(lower, lower + n * width, n as u32))
    }

    fn cell(&self, v: f64) -> u64 {
        let t = (v - self.lower) / (self.upper - self.lower) * self.cells as f64;
        // Clamping keeps states outside the grid (a marble on the rim) in the edge cells.
        (t.floor().max(0.0) as u64).min(self.cells as u64 - 1)
    }
}

/// Discretises a continuous state (e.g. the global x, y, vx, vy, θx, θy) on a grid and,
/// optionally, appends categorical codes, producing one [`StateKey`] by mixed-radix numbering.
///
/// The key of a state is Σ cell_j · Π_{i<j} cells_i (then codes, radix 256 each), so distinct
/// cells have distinct keys. Construction fails if the grid does not fit 64 bits.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(try_from = "GridFields")]
pub struct GridDiscretiser {
    axes: Vec<GridAxis>,
    codes: usize,
}

/// A grid as read, checked by [`GridDiscretiser::new`] before it becomes one (an axis of 0
/// cells would underflow its cell index).
#[derive(serde::Deserialize)]
struct GridFields {
    axes: Vec<GridAxis>,
    codes: usize,
}

impl TryFrom<GridFields> for GridDiscretiser {
    type Error = Error;

    fn try_from(f: GridFields) -> Result<Self> {
        GridDiscretiser::new(f.axes, f.codes)
    }
}

impl GridDiscretiser {
    /// A grid over these axes, followed by `codes` categorical codes (0 for none).
    pub fn new(axes: Vec<GridAxis>, codes: usize) -> Result<Self> {
        // `None` once the count passes 2^128: only whether it fits 64 bits matters then.
        let mut total: Option<u128> = Some(1);
        for (i, a) in axes.iter().enumerate() {
            // The width too: [-1e308, 1e308) has finite bounds and an infinite width, which
            // would put every value in cell 0.
            if !(a.lower.is_finite()
                && a.upper.is_finite()
                && a.upper > a.lower
                && (a.upper - a.lower).is_finite())
            {
                return Err(Error::InvalidParameter {
                    name: "axes",
                    value: format!("axis {i}: [{}, {})", a.lower, a.upper),
                    reason: "an axis needs finite bounds with upper > lower and a finite width",
                });
            }
            if a.cells == 0 {
                return Err(Error::InvalidParameter {
                    name: "axes",
                    value: format!("axis {i}: 0 cells"),
                    reason: "an axis needs at least one cell",
                });
            }
            total = total.and_then(|t| t.checked_mul(u128::from(a.cells)));
        }
        // In closed form: `codes` comes from the caller (Python included) and may be ~2^62.
        let code_space = u32::try_from(codes)
            .ok()
            .and_then(|c| 256u128.checked_pow(c));
        let total = total.zip(code_space).and_then(|(t, c)| t.checked_mul(c));
        match total {
            Some(t) if t <= u128::from(u64::MAX) => Ok(Self { axes, codes }),
            Some(t) => Err(Error::GridTooLarge {
                cells: t.to_string(),
            }),
            None => Err(Error::GridTooLarge {
                cells: "more than 2^128".into(),
            }),
        }
    }

    /// The axes.
    pub fn axes(&self) -> &[GridAxis] {
        &self.axes
    }

    /// Number of categorical codes appended to the key.
    pub fn code_count(&self) -> usize {
        self.codes
    }

    /// The cell indices of a continuous state, one per axis.
    pub fn cells(&self, state: &[f64]) -> Result<Vec<u64>> {
        check_len("state", self.axes.len(), state.len())?;
        check_finite("state", state)?;
        Ok(self
            .axes
            .iter()
            .zip(state)
            .map(|(a, &v)| a.cell(v))
            .collect())
    }

    /// The key of a continuous state (no codes: the grid must have been built with `codes = 0`).
    pub fn key(&self, state: &[f64]) -> Result<StateKey> {
        self.key_with_codes(state, &[])
    }

    /// The key of a continuous state together with categorical codes (e.g. local features).
    pub fn key_with_codes(&self, state: &[f64], codes: &[u8]) -> Result<StateKey> {
        check_len("state", self.axes.len(), state.len())?;
        check_len("codes", self.codes, codes.len())?;
        check_finite("state", state)?;
        let mut key: u64 = 0;
        let mut radix: u64 = 1;
        for (a, &v) in self.axes.iter().zip(state) {
            key += a.cell(v) * radix;
            radix = radix.wrapping_mul(a.cells as u64);
        }
        for &c in codes {
            key += c as u64 * radix;
            radix = radix.wrapping_mul(256);
        }
        Ok(StateKey(key))
    }
}
