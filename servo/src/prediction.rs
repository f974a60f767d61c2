//! Prediction of the features between two camera frames.
//!
//! A frame exposed at t_exp gives s(t_exp); servod runs at 1 kHz, the
//! camera at 30 Hz and tens of ms late. For a static target the features
//! move only with the camera, so to first order (Chaumette & Hutchinson
//! 2006, eq. 1 and 3: ṡ = L_s v_c, v_c = cVe eJe q̇)
//!
//! ```text
//!   s(t) ≈ s(t_exp) + L_s cVe eJe (q(t) − q(t_exp))
//! ```
//!
//! with L_s, cVe eJe evaluated at the exposure instant (the task builder's
//! J, built at q(t_exp)). The same first-order step moves every feature the
//! builder keeps a Jacobian of: the constrained image features and the
//! occluder's view. Allocation-free: Δq is on the stack.

use faer::MatRef;

/// How servod fills the ticks between two frames.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum FeaturePrediction {
    /// Hold the last frame's features (the task still evaluated at the
    /// joint state of the exposure).
    None,
    /// Move them with the camera's own motion since the exposure.
    #[default]
    Joint,
}

impl FeaturePrediction {
    pub const NAMES: &'static [&'static str] = &["none", "joint"];

    pub fn parse(name: &str) -> Option<Self> {
        match name {
            "none" => Some(Self::None),
            "joint" => Some(Self::Joint),
            _ => None,
        }
    }

    pub fn name(self) -> &'static str {
        match self {
            Self::None => "none",
            Self::Joint => "joint",
        }
    }
}

/// s += J Δq for the first `s.len()` rows of `j` (J: rows × dq.len()).
pub fn predict_first_order(s: &mut [f64], j: MatRef<'_, f64>, dq: &[f64]) {
    for (r, v) in s.iter_mut().enumerate() {
        let mut acc = 0.0;
        for (c, d) in dq.iter().enumerate() {
            acc += j[(r, c)] * d;
        }
        *v += acc;
    }
}
