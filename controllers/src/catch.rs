//! The catch: the gains the law balances with for a while after it takes
//! the pendulum over, before the balancing law's own K and additions.
//!
//! Why: the quiet designs weigh x heavily (docs/quiet-balance.md). From a
//! hand's lift they lose the pendulum. The hand still guides it when the
//! supervisor catches it, and the heavy x weight drives the duty to the cap
//! against the hand. In SIL, `scenarios/startup-sequence.toml` and lifts of
//! 1.5, 2 and 3 s swing θ to 0.22–0.41 rad. The builder's gentle gains keep
//! it at the 5° catch angle in all of them. Catching with the builder's
//! gains and handing over after 1, 2 or 4 s passed all four, with the quiet
//! gains' steady RMS (≈ 2.2 mm, 1.5 mrad) after.
//!
//! While the catch holds, the law is the seed's: F = −K_catch·state on the
//! per-axis estimator, no filter, no integral, no feed-forward. Then K goes
//! (its force) linearly from the catch's to the law's over a ramp: the gentle gains
//! leave the cart wherever their limit cycle has it (up to ≈ 0.15 m on the
//! seed), and switching to K = −30 N/m there at once threw campaign runs
//! past the track limit (1000 runs, 43 failed, 2 s hold and no ramp). At the
//! end of the ramp the additions start as they do at a catch today: the
//! integral from zero, the filter from the per-axis estimate.

use crate::gains::Gains;
use crate::estimator::StateEstimate;
use crate::lqr::state_feedback_n;

/// The catch's gains, how long they hold and how long they take to hand
/// over.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CatchGains {
    /// K for the state (θ, θ̇, x − x_ref, ẋ) while the catch holds.
    pub k: [f32; 4],
    /// From the step that starts balancing (the catch, or the first step
    /// of a firmware that starts balancing), µs.
    pub hold_us: u32,
    /// Then the force goes from the catch's to the law's, linearly over
    /// this, µs.
    pub ramp_us: u32,
}

impl CatchGains {
    /// The catch's share of the force `since_us` after the catch: 1 while
    /// it holds, then down to 0 over the ramp; `None` once handed over.
    #[inline]
    pub fn share(&self, since_us: u32) -> Option<f32> {
        if since_us < self.hold_us {
            return Some(1.0);
        }
        let into_us = since_us - self.hold_us;
        // One division, and only during the ramp.
        if into_us < self.ramp_us { Some(1.0 - into_us as f32 / self.ramp_us as f32) } else { None }
    }

    /// The force, unsaturated, with the catch's share `share`: the seed's
    /// law with the catch's K while it holds (to the bit), then the two
    /// laws' forces blended (the same as blending K: the law is linear).
    #[inline]
    pub fn force_raw_n(&self, law: &Gains, state: &StateEstimate, share: f32) -> f32 {
        let caught = state_feedback_n(&self.k, law.x_ref_m, state);
        if share >= 1.0 {
            return caught;
        }
        let own = state_feedback_n(&law.k, law.x_ref_m, state);
        own + share * (caught - own)
    }
}
