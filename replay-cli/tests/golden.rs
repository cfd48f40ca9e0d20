//! Golden test of the `replay` binary (`test_support::golden` says how
//! golden tests work): an open-loop replay of a seed step test. The
//! closed-loop replay of a firmware log is in golden_pil.rs.

use test_support::golden;

mod common;
use common::replay_digest;

#[test]
fn an_open_loop_replay_of_a_step_test_is_as_pinned() {
    if test_support::shared_or_skip("an_open_loop_replay_of_a_step_test_is_as_pinned").is_none() {
        return;
    }
    let dir = test_support::scratch("replay-open");
    // Paths relative to the repository (the binary runs there): the report
    // names its source, and a clone may sit anywhere.
    let file = "../shared/data/seed-step-tests/l40.csv";
    let v = replay_digest(&["run", file, "--format", "csv", "--columns", "index,time_us,pulley_angle_rad", "--duty", "40"], &dir);
    golden::check("replay-open-l40", &v);
}
