//! A suite's entries as JUnit XML (through quick-junit), for CI systems:
//! one testcase per scenario; a run that is not what its scenario states
//! (`[expect]`) as `<failure>` with the failed criteria, runs that could
//! not start as `<error>`, skipped ones as `<skipped>`.

use std::path::PathBuf;
use std::time::Duration;

use quick_junit::{NonSuccessKind, Report, TestCase, TestCaseStatus, TestSuite};
use twin::TwinError;
use twin::suite::{Entry, Verdict};

pub fn junit_xml(entries: &[Entry]) -> Result<String, TwinError> {
    let mut suite = TestSuite::new("scenarios");
    for e in entries {
        let status = match &e.result {
            Verdict::Ran(o) => match e.unexpected() {
                None => TestCaseStatus::success(),
                Some(why) => {
                    let failed: Vec<String> = o.criteria.iter().filter(|c| !c.pass).map(|c| format!("{} = {} (limit {})", c.name, c.value, c.limit)).collect();
                    let mut s = TestCaseStatus::non_success(NonSuccessKind::Failure);
                    s.set_message(format!("not as expected: {why}")).set_description(failed.join("\n"));
                    s
                }
            },
            Verdict::Skipped(why) => {
                let mut s = TestCaseStatus::skipped();
                s.set_message(why.as_str());
                s
            }
            Verdict::Error(err) => {
                let mut s = TestCaseStatus::non_success(NonSuccessKind::Error);
                s.set_message(err.to_string()).set_description(err.to_string());
                s
            }
        };
        let mut case = TestCase::new(e.name.as_str(), status);
        case.set_classname("scenarios");
        case.set_time(Duration::from_secs_f64(e.wall_s));
        case.extra.insert("file".into(), e.file.display().to_string().into());
        suite.add_test_case(case);
    }
    let mut report = Report::new("twin suite");
    report.add_test_suite(suite);
    report.to_string().map_err(|e| TwinError::Io { path: PathBuf::from("junit"), message: e.to_string() })
}
