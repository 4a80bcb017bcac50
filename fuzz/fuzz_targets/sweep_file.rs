//! `recd_campaigns::sweep::file::parse` on any text, as a file in an empty folder, with a case
//! limit of 1,000: no panic, and what it accepts it accepts whole (at most 1,000 cases, each
//! with a 16-hex-digit id, the ids distinct).
#![no_main]

use libfuzzer_sys::fuzz_target;
use recd_campaigns::sweep::file::parse;

const MAX_CASES: usize = 1000;

fuzz_target!(|text: &str| {
    let path = recd_fuzz::path_in_empty_folder("fuzz-sweep.toml");
    let dir = path.parent().expect("a folder");
    if recd_fuzz::names_a_special_file(text, dir) {
        return;
    }
    if let Ok(sweep) = parse(&path, text, MAX_CASES) {
        assert!(sweep.cases.len() <= MAX_CASES);
        let mut ids = std::collections::BTreeSet::new();
        for (i, case) in sweep.cases.iter().enumerate() {
            assert_eq!(case.index, i);
            assert_eq!(case.id.len(), 16);
            assert!(ids.insert(case.id.clone()), "case id {} twice", case.id);
            assert_eq!(case.axis_cells.len(), sweep.axis_columns.len());
        }
        assert_eq!(sweep.hash.len(), 16);
    }
});
