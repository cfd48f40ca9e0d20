//! The LQR gain row: a leaf every law stage reads.

/// The LQR gain row and the cart set-point it regulates to.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Gains {
    /// K for the state (θ, θ̇, x − x_ref, ẋ); F = −K·state.
    pub k: [f32; 4],
    /// Cart set-point in metres from the track centre.
    pub x_ref_m: f32,
}
