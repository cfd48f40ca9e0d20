//! What a scenario says its run gives: the verdict of its criteria and the
//! kill it ends with. `twin suite` and the tests hold every scenario to it,
//! so a scenario whose outcome changes is a failure even when its criteria
//! would take either outcome.
//!
//! ```toml
//! [expect]
//! verdict = "pass"   # "pass": every criterion holds; "fail": one does not
//! killed = "none"    # "none", "angle", "limit_switch" or "track_end"
//! ```

use serde::{Deserialize, Serialize};

use crate::sim::RunOutcome;

#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum ExpectedVerdict {
    Pass,
    Fail,
}

/// The kill a run ends with; `None`: it is not killed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum ExpectedKill {
    None,
    Angle,
    LimitSwitch,
    TrackEnd,
}

impl ExpectedKill {
    /// The kill reason as the run's metrics name it.
    pub fn reason(self) -> Option<&'static str> {
        match self {
            ExpectedKill::None => None,
            ExpectedKill::Angle => Some("angle"),
            ExpectedKill::LimitSwitch => Some("limit_switch"),
            ExpectedKill::TrackEnd => Some("track_end"),
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct Expect {
    pub verdict: ExpectedVerdict,
    pub killed: ExpectedKill,
}

impl Expect {
    /// Whether `outcome` is what is expected; if not, what differs.
    pub fn check(&self, outcome: &RunOutcome) -> Result<(), String> {
        let mut wrong = Vec::new();
        let passed = outcome.pass;
        if passed != (self.verdict == ExpectedVerdict::Pass) {
            let failed: Vec<&str> = outcome.criteria.iter().filter(|c| !c.pass).map(|c| c.name.as_str()).collect();
            wrong.push(if passed { "passed, expected to fail".to_string() } else { format!("failed ({}), expected to pass", failed.join(", ")) });
        }
        let killed = outcome.metrics.kill_reason.as_deref();
        if killed != self.killed.reason() {
            wrong.push(format!("killed: {}, expected {}", killed.unwrap_or("none"), self.killed.reason().unwrap_or("none")));
        }
        if wrong.is_empty() { Ok(()) } else { Err(wrong.join("; ")) }
    }
}
