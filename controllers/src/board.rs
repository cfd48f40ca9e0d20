//! What the firmware reads from the board each period: a leaf the
//! supervisor and the controller both take.

/// Everything the firmware reads from the board each period.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct BoardInputs {
    /// Cart encoder counter (x2 decoding), as accumulated by the ISR.
    pub cart_counts: i32,
    /// Pendulum encoder counter (x2 decoding), as accumulated by the ISR.
    pub pendulum_counts: i32,
    /// D6 HIGH: the switch at the motor end (x = +half-travel) is closed.
    pub limit_switch_pressed: bool,
}
