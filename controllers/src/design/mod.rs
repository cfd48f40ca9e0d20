//! Host-side LQR design (continuous, discrete, sampled-data) and the gains file.
//!
//! All matrices are `nalgebra::DMatrix<f64>` (n states, m inputs); every
//! design gives K for the law u = −Kx and refuses bad input with a
//! [`DesignError`] instead of panicking.
//!
//! * [`continuous_lqr`]: CARE (sign function + Newton–Kleinman).
//! * [`zoh`]: zero-order-hold discretisation.
//! * [`discrete_lqr`]: DARE with optional cross term (doubling + Newton–Hewer).
//! * [`dare_lqr`]: the plain discrete design, `discrete_lqr(zoh(A, B, T), Q, R, None)`.
//! * [`sampled_data_lqr`]: the continuous cost sampled exactly (Van Loan).
//! * [`design`]: one entry point selected by [`Method`].
//! * [`gains_file`]: the TOML gains file.
//! * [`gains_choice`]: which gains a run uses, and the rig-stamp policy.
//! * [`rig_config`]: a rig's hardware profile → the controller's constants.
//! * [`swing_up`]: the gains file's `[swing_up]` → the swing-up's constants.
//! * [`realisation`]: rig + design + realisation (arithmetic, start mode,
//!   lead) → what is flashed and run, with the loop period and latency rules.

pub mod catch;
pub mod compensation;
pub mod discretize;
pub mod error;
pub mod gains_choice;
pub mod gains_file;
pub mod lqr;
pub mod method;
pub mod observer;
pub mod param;
pub mod realisation;
pub mod riccati;
pub mod rig_config;
pub mod swing_up;
mod validate;

pub use catch::{CatchParams, MAX_CATCH_HOLD_S};
pub use compensation::{BalanceParams, DeadBandParams, IntegralParams, design_lqi};
pub use discretize::{SampledCost, sampled_cost, zoh};
pub use error::DesignError;
pub use gains_choice::{GainsChoice, GainsError, ResolvedGains, resolve as resolve_gains, rig_stamp, stamp_mismatch};
pub use gains_file::{GainsFile, GainsFileError, RigStamp};
pub use lqr::{
    LqrDesign, Method, continuous_lqr, dare_lqr, design, discrete_lqr, sampled_data_lqr, upright_ab,
};
pub use observer::{NoiseSpec, ObserverDesign, ObserverParams, design_observer, observer_gains, rig_noise};
pub use rig_config::{ConfigError, EstimatorChoice, config_rust_expr, controller_config};
pub use swing_up::{SwingUpParams, swing_up_config};
pub use realisation::{FirmwareTiming, RealiseError, Realisation, Resolved, apply_arithmetic, design_config, loop_period_s, resolve as resolve_realisation, sample_lead_s};
pub use riccati::{RiccatiSolution, care_residual, dare_residual, solve_care, solve_dare};
pub use validate::{PSD_TOL, SYMMETRY_TOL};
