//! The balancing law as its stages, composed once for both number
//! representations: the feedback (−K·state, or the catch's K and its blend
//! while the catch holds), the integral's force, the dead-band feed-forward
//! on the request, the force limit, force → duty.
//!
//! Each arithmetic says how it does each stage, and [`balance`] says in
//! which order they combine. The f32 law runs through it (the seed
//! firmware's law, the catch and the additions are one `FloatStages` in
//! [`crate::controller`], operation for operation as before). The integer
//! law (`counts_law::CountsLaw::duty_and_force_with`) combines its stages
//! in the same order in one function of its own: written as `Stages` it
//! computed the same numbers, but the AVR's code for it took ≈ 100 cycles
//! more per step (quiet-lqi-integer.elf's RUNNING mean 2 509 against
//! 2 410, over Step 13's 2 500), moves and spills in the inlined loop.

/// How one arithmetic does each stage of one balancing step.
pub trait Stages {
    /// A force in the arithmetic's units (newtons, or 2⁻¹⁶ duty counts).
    type Force: Copy;
    /// −K·state: the law's K, the catch's, or their blend.
    fn feedback(&mut self) -> Self::Force;
    /// The integral action's force this sample; `None` when the law has
    /// none (or it waits for the catch to hand over).
    fn integral(&self) -> Option<Self::Force>;
    /// The feed-forward for a request; `None` when the law has none (or
    /// the catch holds).
    fn feed_forward(&mut self, request: Self::Force) -> Option<Self::Force>;
    fn sum(a: Self::Force, b: Self::Force) -> Self::Force;
    /// The request held to the force limit.
    fn limit(&self, request: Self::Force) -> Self::Force;
    /// The limited force as a signed duty within the cap.
    fn duty(&self, force: Self::Force) -> i16;
}

/// One balancing step: the duty, and the limited force it came from.
#[inline(always)]
pub fn balance<S: Stages>(stages: &mut S) -> (i16, S::Force) {
    let mut request = stages.feedback();
    if let Some(integral) = stages.integral() {
        request = S::sum(request, integral);
    }
    if let Some(feed_forward) = stages.feed_forward(request) {
        request = S::sum(request, feed_forward);
    }
    let force = stages.limit(request);
    (stages.duty(force), force)
}
