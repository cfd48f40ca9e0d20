//! The typed error of the gain design.

use core::fmt;

use super::method::Method;

/// Everything that can make a gain design refuse its inputs or fail.
///
/// Every public design function returns this instead of panicking; its
/// `Display` says in words what was wrong and with which numbers.
#[derive(Debug, Clone, PartialEq)]
pub enum DesignError {
    /// A matrix (or the period) holds a NaN or an infinity.
    NonFinite {
        /// Which input, e.g. `"A"`, `"Q"`, `"period_s"`.
        what: &'static str,
    },
    /// A matrix has the wrong shape for the others.
    DimensionMismatch {
        /// Which input.
        what: &'static str,
        /// The (rows, columns) it must have.
        expected: (usize, usize),
        /// The (rows, columns) it has.
        found: (usize, usize),
    },
    /// There are no states or no inputs.
    Empty {
        /// Which dimension is zero, `"states"` or `"inputs"`.
        what: &'static str,
    },
    /// A weight that must be symmetric is not (beyond the tolerance).
    NotSymmetric {
        /// Which weight.
        what: &'static str,
        /// max |M − Mᵀ| over its entries.
        asymmetry: f64,
        /// The tolerance it was held to.
        tolerance: f64,
    },
    /// A weight that must be positive semi-definite has a negative eigenvalue.
    NotPositiveSemidefinite {
        /// Which weight (`"Q"`, or `"Q - N R^-1 N^T"` with a cross term).
        what: &'static str,
        /// Its smallest symmetric eigenvalue.
        min_eigenvalue: f64,
        /// The tolerance it was held to (eigenvalues ≥ −tolerance pass).
        tolerance: f64,
    },
    /// A weight that must be positive definite is not.
    NotPositiveDefinite {
        /// Which weight (`"R"`).
        what: &'static str,
        /// Its smallest symmetric eigenvalue.
        min_eigenvalue: f64,
    },
    /// (A, B) has an uncontrollable mode that is not asymptotically stable,
    /// so no feedback can stabilise the plant.
    NotStabilizable {
        /// The offending eigenvalue of A (re, im).
        eigenvalue: (f64, f64),
        /// `true` for a discrete-time pair (|λ| ≥ 1 is unstable),
        /// `false` for continuous time (Re λ ≥ 0 is unstable).
        discrete: bool,
    },
    /// The sample period is zero, negative or not finite.
    InvalidPeriod {
        /// The period given, in seconds.
        period_s: f64,
    },
    /// A sampled method was asked for without a period.
    MissingPeriod {
        /// The method that needs it.
        method: Method,
    },
    /// An iterative solver hit its iteration cap.
    NoConvergence {
        /// Which solver.
        solver: &'static str,
        /// How many iterations it ran.
        iterations: usize,
    },
    /// The solution does not satisfy its Riccati equation closely enough.
    ResidualTooLarge {
        /// The relative Frobenius residual reached.
        residual: f64,
        /// The bound it had to meet.
        tolerance: f64,
    },
    /// A matrix that had to be inverted was (numerically) singular.
    Singular {
        /// Which matrix, in words.
        what: &'static str,
    },
    /// The Riccati equation has no stabilising solution, typically because a
    /// mode on the stability boundary is unobservable from the weight Q.
    NoStabilizingSolution {
        /// What showed it.
        detail: &'static str,
    },
    /// The gain found does not stabilise the closed loop (e.g. the weights
    /// leave an unstable mode unobservable).
    NotStabilizing {
        /// Largest real part (continuous) or largest magnitude (discrete) of
        /// the closed-loop eigenvalues.
        worst: f64,
        /// `true` for discrete time.
        discrete: bool,
    },
    /// An eigenvalue decomposition did not converge.
    EigenDecomposition {
        /// Of which matrix.
        what: &'static str,
    },
    /// The balancing filter (or the integral action) cannot be designed for
    /// this rig and these parameters.
    Observer {
        /// What is wrong, with the numbers.
        message: String,
    },
}

impl fmt::Display for DesignError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::NonFinite { what } => {
                write!(f, "{what} contains a NaN or an infinite value")
            }
            Self::DimensionMismatch {
                what,
                expected,
                found,
            } => write!(
                f,
                "dimension mismatch: {what} is {}x{} but must be {}x{}",
                found.0, found.1, expected.0, expected.1
            ),
            Self::Empty { what } => write!(f, "the system has no {what}"),
            Self::NotSymmetric {
                what,
                asymmetry,
                tolerance,
            } => write!(
                f,
                "{what} is not symmetric: max |{what} - {what}^T| = {asymmetry:e} exceeds the tolerance {tolerance:e}"
            ),
            Self::NotPositiveSemidefinite {
                what,
                min_eigenvalue,
                tolerance,
            } => write!(
                f,
                "{what} is not positive semi-definite: its smallest eigenvalue is {min_eigenvalue:e} (< -{tolerance:e})"
            ),
            Self::NotPositiveDefinite {
                what,
                min_eigenvalue,
            } => write!(
                f,
                "{what} is not positive definite: its smallest eigenvalue is {min_eigenvalue:e}"
            ),
            Self::NotStabilizable {
                eigenvalue,
                discrete,
            } => {
                let (re, im) = eigenvalue;
                let why = if *discrete {
                    format!("|lambda| = {:.6} >= 1", re.hypot(*im))
                } else {
                    "Re(lambda) >= 0".to_string()
                };
                write!(
                    f,
                    "(A, B) is not stabilisable: the eigenvalue {re:.6}{im:+.6}i of A ({why}) is uncontrollable (PBH rank [A - lambda I, B] < n)"
                )
            }
            Self::InvalidPeriod { period_s } => write!(
                f,
                "invalid sample period {period_s} s: it must be finite and > 0"
            ),
            Self::MissingPeriod { method } => write!(
                f,
                "the {} method needs a sample period, but none was given",
                method.name()
            ),
            Self::NoConvergence { solver, iterations } => write!(
                f,
                "the {solver} did not converge within {iterations} iterations"
            ),
            Self::ResidualTooLarge {
                residual,
                tolerance,
            } => write!(
                f,
                "the Riccati solution's relative residual {residual:e} exceeds the tolerance {tolerance:e}"
            ),
            Self::Singular { what } => write!(f, "{what} is singular"),
            Self::NoStabilizingSolution { detail } => write!(
                f,
                "the Riccati equation has no stabilising solution ({detail}); is a mode on the stability boundary unobservable from Q?"
            ),
            Self::NotStabilizing { worst, discrete } => {
                if *discrete {
                    write!(
                        f,
                        "the designed gain does not stabilise the loop: the largest closed-loop eigenvalue magnitude is {worst} (>= 1)"
                    )
                } else {
                    write!(
                        f,
                        "the designed gain does not stabilise the loop: the largest closed-loop real part is {worst} (>= 0)"
                    )
                }
            }
            Self::EigenDecomposition { what } => {
                write!(f, "the eigenvalue decomposition of {what} did not converge")
            }
            Self::Observer { message } => write!(f, "{message}"),
        }
    }
}

impl std::error::Error for DesignError {}
