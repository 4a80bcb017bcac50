//! `recd_campaigns::test_plan::plan::parse` on any text, as a file in an empty folder: no
//! panic, and a plan it accepts has steps, each a command line of a known kind with a
//! timeout, positive and at most `MAX_TIMEOUT_S`.
#![no_main]

use libfuzzer_sys::fuzz_target;
use recd_campaigns::test_plan::plan::{parse, MAX_TIMEOUT_S};

fuzz_target!(|text: &str| {
    let path = recd_fuzz::path_in_empty_folder("fuzz-plan.toml");
    let dir = path.parent().expect("a folder");
    if recd_fuzz::names_a_special_file(text, dir) {
        return;
    }
    if let Ok(plan) = parse(&path, text) {
        assert!(!plan.steps.is_empty());
        for step in &plan.steps {
            assert!(["sim", "replay", "bench"].contains(&step.kind.as_str()));
            let t = step.timeout_s;
            assert!(t > 0.0 && t <= MAX_TIMEOUT_S, "timeout {t} s");
            let line = step.command_line(&dir.join("step.mcap"));
            assert_eq!(line[0], step.kind);
        }
    }
});
