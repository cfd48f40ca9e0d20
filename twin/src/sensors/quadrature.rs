//! An encoder's two channels as a processor's pins see them: the edges of
//! channels A and B at the instants the shaft crosses them.
//!
//! The quadrature state index q = ⌊φ · 2·cpr / 2π⌋ (cpr: the x2 counts per
//! revolution), so channel A changes exactly at the angles where the
//! counting [`super::Encoder`] counts: an x2 decoding of these edges
//! (`controllers::encoder::quadrature_x2_step`) gives its counts. A leads B
//! in the direction the counter increases.

/// Which channel an edge is on.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Channel {
    A,
    B,
}

/// One level change of one channel at time `at` (in the caller's unit:
/// AVR cycles for the firmware board).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ChannelEdge {
    pub at: u64,
    pub channel: Channel,
    pub high: bool,
}

/// The channels of one encoder, following its shaft.
#[derive(Debug, Clone)]
pub struct QuadratureEdges {
    states_per_rad: f64,
    counts_increase_with_angle: bool,
    q: i64,
}

impl QuadratureEdges {
    pub fn new(counts_per_rev: u32, counts_increase_with_angle: bool, angle_rad: f64) -> QuadratureEdges {
        let states_per_rad = 2.0 * counts_per_rev as f64 / std::f64::consts::TAU;
        QuadratureEdges { states_per_rad, counts_increase_with_angle, q: (angle_rad * states_per_rad).floor() as i64 }
    }

    /// The channels of `encoder`'s disc with its shaft at `angle_rad`.
    pub fn of(encoder: &super::Encoder, angle_rad: f64) -> QuadratureEdges {
        QuadratureEdges::new(encoder.counts_per_rev(), encoder.counts_increase_with_angle(), angle_rad)
    }

    /// (A, B) for a state index.
    pub fn levels_of(&self, q: i64) -> (bool, bool) {
        let a = (q >> 1) & 1 == 1;
        let b = ((q - 1) >> 1) & 1 == 1;
        (a, if self.counts_increase_with_angle { b } else { !b })
    }

    pub fn levels(&self) -> (bool, bool) {
        self.levels_of(self.q)
    }

    /// Move the shaft to `angle_rad` at `at`: one edge per state passed (a
    /// jump of several states — never at the rig's speeds and 1 µs steps —
    /// is spread one unit of time apart so a decoder sees a legal sequence).
    pub fn follow(&mut self, angle_rad: f64, at: u64, out: &mut Vec<ChannelEdge>) {
        let target = (angle_rad * self.states_per_rad).floor() as i64;
        let mut t = at;
        while self.q != target {
            let (a0, b0) = self.levels();
            self.q += (target - self.q).signum();
            let (a1, b1) = self.levels();
            if a1 != a0 {
                out.push(ChannelEdge { at: t, channel: Channel::A, high: a1 });
            }
            if b1 != b0 {
                out.push(ChannelEdge { at: t, channel: Channel::B, high: b1 });
            }
            t += 1;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The generated channels, decoded as the firmware's ISR does, give the
    /// counting encoder's counts, in both directions and both polarities.
    #[test]
    fn generated_edges_decode_to_the_counting_encoders_counts() {
        for increases in [true, false] {
            let cpr = 1024;
            let start = 0.0123;
            let mut gen_edges = QuadratureEdges::new(cpr, increases, start);
            let mut reference = crate::sensors::Encoder::new(start, cpr, increases);
            let mut b = gen_edges.levels().1;
            let mut counts: i32 = 0;
            let mut edges = Vec::new();
            for i in 0..4000 {
                let angle = start + 0.3 * (i as f64 * 0.01).sin() + 1e-4 * i as f64;
                edges.clear();
                gen_edges.follow(angle, i, &mut edges);
                for e in &edges {
                    match e.channel {
                        Channel::A => counts = counts.wrapping_add(controllers::encoder::quadrature_x2_step(e.high, b) as i32),
                        Channel::B => b = e.high,
                    }
                }
                assert_eq!(counts, reference.counts(angle), "increases {increases}, step {i}, angle {angle}");
            }
        }
    }

    #[test]
    fn channels_follow_the_gray_sequence() {
        let g = QuadratureEdges::new(1024, true, 0.0);
        let seq: Vec<(bool, bool)> = (-2..6).map(|q| g.levels_of(q)).collect();
        for w in seq.windows(2) {
            let changed = (w[0].0 != w[1].0) as u8 + (w[0].1 != w[1].1) as u8;
            assert_eq!(changed, 1, "{seq:?}");
        }
    }
}
