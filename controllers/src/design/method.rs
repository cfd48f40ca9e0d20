//! How a gain is designed: the method a gains file names.

use serde::{Deserialize, Serialize};

/// How a gain was designed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Method {
    /// Continuous-time LQR (CARE) on (A, B) with weights (Q, R).
    Continuous,
    /// DARE on the ZOH plant (Ad, Bd) with the weights (Q, R) used as they
    /// are, per sample.
    Discrete,
    /// Sampled-data LQR: the continuous cost over each sample, with a ZOH
    /// input, minimised on the ZOH plant (Qd, Rd and cross term Nd).
    Sampled,
}

impl Method {
    /// The lowercase name used in gains files: "continuous", "discrete",
    /// "sampled".
    pub fn name(self) -> &'static str {
        match self {
            Self::Continuous => "continuous",
            Self::Discrete => "discrete",
            Self::Sampled => "sampled",
        }
    }

    /// Whether the method designs for a sampled (discrete-time) loop, and so
    /// needs a period.
    pub fn is_sampled(self) -> bool {
        !matches!(self, Self::Continuous)
    }
}

impl core::fmt::Display for Method {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(self.name())
    }
}
