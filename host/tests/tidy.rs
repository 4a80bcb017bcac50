//! Tidy (as rust-analyzer's): the host crates (`host/src`, `host/engine/src`,
//! `host/campaigns/src`, `host/log/src`) stay a house one can find one's way in. A non-test
//! function longer than 80 lines or a file longer than 800 fails, unless the allow-list below
//! names it; an allowed one may shrink but never grow past its recorded size, and an entry that
//! no longer needs its exception must be removed (so the list only gets shorter).
//!
//! And no file of the repository refers to anything outside it: the contract is
//! `docs/contract.md`, and a citation of one of its sections names one it has
//! (`references_stay_inside_the_repository`).

use std::path::{Path, PathBuf};

const MAX_FN_LINES: usize = 80;
const MAX_FILE_LINES: usize = 800;

/// (path under host/, function name or "" for the file, lines today, why it is still long).
/// Each entry may only shrink; each is work left, and says what it is waiting for.
const ALLOWED: &[(&str, &str, usize, &str)] = &[];

fn rust_files(dir: &Path, out: &mut Vec<PathBuf>) {
    for entry in std::fs::read_dir(dir).expect("a source folder") {
        let path = entry.expect("entry").path();
        if path.is_dir() {
            rust_files(&path, out);
        } else if path.extension().is_some_and(|e| e == "rs") {
            out.push(path);
        }
    }
}

/// The line without its `//` comment and with string and char literals emptied, so that only
/// code braces count.
fn code_of(line: &str) -> String {
    let mut out = String::new();
    let mut chars = line.chars().peekable();
    while let Some(c) = chars.next() {
        match c {
            '/' if chars.peek() == Some(&'/') => break,
            '"' => {
                while let Some(d) = chars.next() {
                    match d {
                        '\\' => {
                            chars.next();
                        }
                        '"' => break,
                        _ => {}
                    }
                }
                out.push_str("\"\"");
            }
            '\'' => {
                // A char literal ('{', '\n') or a lifetime ('a): skip a literal's body only.
                let rest: String = chars.clone().take(3).collect();
                if rest.starts_with('\\') || rest.chars().nth(1) == Some('\'') {
                    for d in chars.by_ref() {
                        if d == '\'' {
                            break;
                        }
                    }
                }
                out.push('\'');
            }
            _ => out.push(c),
        }
    }
    out
}

/// The name of the function a line starts, if it does (`pub(crate) const fn name(` and so on).
fn fn_name(code: &str) -> Option<&str> {
    let mut words = code.trim_start();
    for prefix in [
        "pub(crate) ",
        "pub(super) ",
        "pub ",
        "const ",
        "async ",
        "unsafe ",
    ] {
        words = words.strip_prefix(prefix).unwrap_or(words);
    }
    let rest = words.strip_prefix("fn ")?;
    let end = rest.find(|c: char| !(c.is_alphanumeric() || c == '_'))?;
    Some(&rest[..end])
}

/// (name, lines) of every function in `text` outside `#[cfg(test)]` modules.
fn functions(text: &str) -> Vec<(String, usize)> {
    let lines: Vec<String> = text.lines().map(code_of).collect();
    let mut out = Vec::new();
    let mut k = 0;
    while k < lines.len() {
        if lines[k].trim() == "#[cfg(test)]" {
            break; // test modules sit at the end of a file
        }
        if let Some(name) = fn_name(&lines[k]) {
            let (mut depth, mut opened, mut end) = (0i32, false, k);
            for (j, line) in lines.iter().enumerate().skip(k) {
                for c in line.chars() {
                    match c {
                        '{' => {
                            depth += 1;
                            opened = true;
                        }
                        '}' => depth -= 1,
                        _ => {}
                    }
                }
                end = j;
                if (opened && depth <= 0) || (!opened && line.trim_end().ends_with(';')) {
                    break;
                }
            }
            out.push((name.to_string(), end - k + 1));
        }
        k += 1;
    }
    out
}

#[test]
fn host_functions_and_files_stay_small() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let mut files = Vec::new();
    for dir in [
        "src",
        "engine/src",
        "campaigns/src",
        "log/src",
        "fmu/src",
        "fe/src",
        "vehicle/src",
    ] {
        rust_files(&root.join(dir), &mut files);
    }
    assert!(
        files.iter().any(|f| f.ends_with("log/src/lib.rs")),
        "the log crate is walked"
    );
    files.sort();
    let mut problems = Vec::new();
    let mut used = vec![false; ALLOWED.len()];
    let mut check = |file: &str, name: &str, lines: usize, limit: usize| {
        let allowed = ALLOWED
            .iter()
            .position(|(f, n, _, _)| *f == file && *n == name);
        let what = if name.is_empty() {
            file.to_string()
        } else {
            format!("{file}: fn {name}")
        };
        match allowed {
            Some(i) => {
                used[i] = true;
                let (_, _, allowed_lines, why) = ALLOWED[i];
                if lines > allowed_lines {
                    problems.push(format!(
                        "{what} grew to {lines} lines (allowed: at most {allowed_lines}, since {why}; the aim is {limit})"
                    ));
                } else if lines <= limit {
                    problems.push(format!(
                        "{what} is down to {lines} lines: remove it from the allow-list"
                    ));
                }
            }
            None if lines > limit => {
                problems.push(format!("{what} has {lines} lines (limit {limit})"))
            }
            None => {}
        }
    };
    for path in &files {
        let rel = path
            .strip_prefix(root)
            .expect("under host/")
            .to_string_lossy()
            .replace('\\', "/");
        let text = std::fs::read_to_string(path).expect("read");
        check(&rel, "", text.lines().count(), MAX_FILE_LINES);
        for (name, lines) in functions(&text) {
            check(&rel, &name, lines, MAX_FN_LINES);
        }
    }
    for (i, (f, n, _, _)) in ALLOWED.iter().enumerate() {
        if !used[i] {
            problems.push(format!("allow-list entry {f} {n} names nothing: remove it"));
        }
    }
    assert!(problems.is_empty(), "tidy:\n{}", problems.join("\n"));
}

#[test]
fn the_counter_sees_functions_braces_and_literals() {
    let text = "pub(crate) fn a(x: u8) -> u8 {\n    let s = \"}}{\";\n    let c = '}';\n    // }\n    x\n}\nfn b();\nconst fn c<'a>(s: &'a str) {\n}\n#[cfg(test)]\nfn t() {\n}\n";
    assert_eq!(
        functions(text),
        vec![("a".into(), 6), ("b".into(), 1), ("c".into(), 2)]
    );
}

/// Every file of the repository (build outputs, Git's own files and installed packages left
/// out), with its path relative to the root; files over 4 MiB are not ours to read.
fn repository_files(dir: &Path, root: &Path, out: &mut Vec<(String, String)>) {
    for entry in std::fs::read_dir(dir).expect("a folder") {
        let path = entry.expect("entry").path();
        let name = path.file_name().and_then(|n| n.to_str()).unwrap_or("");
        if path.is_dir() {
            // Fuzz inputs (fuzz/corpus, fuzz/artifacts) are the fuzzer's mutations of the
            // shipped files, not documents: they may hold any text.
            let fuzz_data = dir.ends_with("fuzz") && ["corpus", "artifacts"].contains(&name);
            if !["target", ".git", "node_modules"].contains(&name) && !fuzz_data {
                repository_files(&path, root, out);
            }
        } else if std::fs::metadata(&path).is_ok_and(|m| m.len() <= 4 << 20) {
            let bytes = std::fs::read(&path).expect("read");
            let rel = path.strip_prefix(root).expect("under the root");
            out.push((
                rel.to_string_lossy().replace('\\', "/"),
                String::from_utf8_lossy(&bytes).into_owned(),
            ));
        }
    }
}

/// The section numbers of docs/contract.md (`3`, `3.4`), each from a heading that carries its
/// anchor (`<a id="s3-4"></a>3.4 …`).
fn contract_sections(contract: &str) -> Vec<String> {
    let mut sections = Vec::new();
    for line in contract.lines().filter(|l| l.starts_with('#')) {
        let Some(rest) = line.split("<a id=\"s").nth(1) else {
            continue;
        };
        let (id, title) = rest.split_once("\"></a>").expect("an anchor closes");
        let number = title.split_whitespace().next().unwrap_or("");
        let number = number.trim_end_matches('.');
        assert_eq!(
            id.replace('-', "."),
            number,
            "docs/contract.md: the anchor `s{id}` is not its heading's number: {line}"
        );
        sections.push(number.to_string());
    }
    sections
}

/// The section numbers cited in `text` after each of `markers` (`docs/contract.md §3.4`).
fn citations<'a>(text: &'a str, markers: &[&str]) -> Vec<&'a str> {
    let mut out = Vec::new();
    for marker in markers {
        for (at, _) in text.match_indices(marker) {
            let rest = &text[at + marker.len()..];
            let end = rest
                .find(|c: char| !(c.is_ascii_digit() || c == '.'))
                .unwrap_or(rest.len());
            let number = rest[..end].trim_end_matches('.');
            if !number.is_empty() {
                out.push(number);
            }
        }
    }
    out
}

/// Nothing in the repository points outside it: no file names the product specification or the
/// shared folder it lived in beside the repository (a clone has neither); the contract is
/// `docs/contract.md`, and every citation of one of its sections (`docs/contract.md §3.4`, in
/// files that cannot hold `§`: `docs/contract.md section 3.4`, and `§3.4` inside the contract)
/// names a section it has, whose anchor is its number.
#[test]
fn references_stay_inside_the_repository() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let mut files = Vec::new();
    repository_files(&root, &root, &mut files);
    let contract = files
        .iter()
        .find(|(p, _)| p == "docs/contract.md")
        .map(|(_, t)| t.clone())
        .expect("docs/contract.md");
    let sections = contract_sections(&contract);
    assert!(sections.len() > 20, "the contract's sections: {sections:?}");
    // Spelled in pieces, so that this file does not name them itself.
    let outside = [
        ["SPEC", ".md"].concat(),
        ["SPEC", " §"].concat(),
        ["SPEC", " section"].concat(),
        ["..", "/shared"].concat(),
    ];
    let anchor_link = ["contract.md", "#s"].concat();
    let mut problems = Vec::new();
    for (path, text) in &files {
        for (i, line) in text.lines().enumerate() {
            for needle in &outside {
                if line.contains(needle.as_str()) {
                    problems.push(format!(
                        "{path}:{}: `{needle}` is outside the repository",
                        i + 1
                    ));
                }
            }
        }
        let mut markers = vec!["docs/contract.md §", "docs/contract.md section "];
        if path == "docs/contract.md" {
            markers.push("§");
        }
        for number in citations(text, &markers) {
            if !sections.iter().any(|s| s == number) {
                problems.push(format!("{path}: docs/contract.md has no section {number}"));
            }
        }
        for (at, _) in text.match_indices(anchor_link.as_str()) {
            let id: String = text[at + anchor_link.len()..]
                .chars()
                .take_while(|c| c.is_ascii_digit() || *c == '-')
                .collect();
            if !sections.contains(&id.replace('-', ".")) {
                problems.push(format!("{path}: docs/contract.md has no anchor `s{id}`"));
            }
        }
    }
    assert!(problems.is_empty(), "tidy:\n{}", problems.join("\n"));
}

#[test]
fn citations_are_read_with_their_numbers() {
    let text = "see docs/contract.md §3.4. and docs/contract.md §5, docs/contract.md §N, \
                docs/contract.md section 4.2: done";
    assert_eq!(
        citations(text, &["docs/contract.md §", "docs/contract.md section "]),
        ["3.4", "5", "4.2"]
    );
    let contract = "# T\n## <a id=\"s3\"></a>3. CAN\n### <a id=\"s3-4\"></a>3.4 E2E\n";
    assert_eq!(contract_sections(contract), ["3", "3.4"]);
}

/// The layers of the engine (`host/engine/src`), lowest first: a module may use modules of its
/// own layer and of the layers below it, never one above (ARCHITECTURE.md, "Layers"). A module
/// is a top-level file or folder of `host/engine/src`, and under `runs/` a run's file or folder.
/// Above the engine, the crates are the layers (recd-engine, then recd-campaigns, then the
/// `recd` binary), and Cargo refuses a circle between them.
const LAYERS: &[(&str, &[&str])] = &[
    ("base", &["error", "files", "progress", "render", "log"]),
    (
        "parts",
        &[
            "devices", "bus", "params", "summary", "realtime", "run_log", "live",
        ],
    ),
    ("loop", &["closed_loop"]),
    ("spec", &["spec"]),
    (
        "runs",
        &[
            "runs/sim",
            "runs/replay",
            "runs/bench",
            "runs/rig_sim",
            "runs/firmware_process",
            "runs/calibrate",
            "runs/convert",
            "runs",
        ],
    ),
    ("root", &["lib"]),
];

/// Imports that still point up, each with what removes it. The list may only shrink: an entry
/// that no longer occurs fails the test until it is removed.
const UPWARD_STILL: &[(&str, &str, &str)] = &[];

/// The module (see [`LAYERS`]) of the path `parts` under `host/engine/src` (its last part a
/// file's stem or a folder's `mod`); the re-exports of `render` through `runs` count as `render`.
fn module_of(parts: &[&str]) -> String {
    match parts {
        ["runs", "output" | "render" | "Report", ..] => "render".into(),
        ["runs", "mod"] | ["runs"] => "runs".into(),
        ["runs", m, ..] => format!("runs/{m}"),
        [m, ..] => m.to_string(),
        [] => String::new(),
    }
}

/// Every `crate::…` and `super::…` path of a file's code, as (line, the module it names).
fn imports(file_parts: &[&str], text: &str) -> Vec<(usize, String)> {
    let mut out = Vec::new();
    for (i, line) in text.lines().enumerate() {
        let code = code_of(line);
        let t = code.trim_start();
        if t.starts_with("//") || t.starts_with('#') && t.contains("doc") {
            continue;
        }
        for start in ["crate::", "super::"] {
            for (at, _) in code.match_indices(start) {
                let prev = code[..at].chars().next_back();
                if prev.is_some_and(|c| c.is_alphanumeric() || c == '_' || c == '$' || c == ':') {
                    continue;
                }
                let path: Vec<&str> = code[at..]
                    .split(|c: char| !(c.is_alphanumeric() || c == '_' || c == ':'))
                    .next()
                    .unwrap_or("")
                    .split("::")
                    .filter(|s| !s.is_empty())
                    .collect();
                let mut base: Vec<&str> = Vec::new();
                let mut rest = &path[..];
                if path.first() == Some(&"crate") {
                    rest = &path[1..];
                } else {
                    // `super` of a file `a/b.rs` is `a`; of `a/b/mod.rs`, also `a`.
                    base.extend_from_slice(file_parts);
                    if base.last() == Some(&"mod") {
                        base.pop();
                    }
                    while rest.first() == Some(&"super") {
                        base.pop();
                        rest = &rest[1..];
                    }
                }
                base.extend_from_slice(rest);
                out.push((i + 1, module_of(&base)));
            }
        }
    }
    out
}

#[test]
fn layers_point_down() {
    let layer_of = |m: &str| LAYERS.iter().position(|(_, ms)| ms.contains(&m));
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("engine/src");
    let mut files = Vec::new();
    rust_files(&src, &mut files);
    files.sort();
    let mut problems = Vec::new();
    let mut upward = std::collections::BTreeSet::new();
    for path in &files {
        let rel = path.strip_prefix(&src).expect("under src");
        let rel_text = rel.with_extension("").to_string_lossy().replace('\\', "/");
        let parts: Vec<&str> = rel_text.split('/').collect();
        let own = module_of(&parts);
        let Some(own_layer) = layer_of(&own) else {
            problems.push(format!(
                "host/engine/src/{rel_text}: module `{own}` is in no layer"
            ));
            continue;
        };
        let text = std::fs::read_to_string(path).expect("read");
        let code = text.split("#[cfg(test)]").next().unwrap_or("");
        for (line, target) in imports(&parts, code) {
            if target == own || target.is_empty() {
                continue;
            }
            let Some(layer) = layer_of(&target) else {
                problems.push(format!(
                    "host/engine/src/{rel_text}.rs:{line}: `{target}` is in no layer"
                ));
                continue;
            };
            if layer > own_layer {
                if UPWARD_STILL
                    .iter()
                    .any(|(a, b, _)| *a == own && *b == target)
                {
                    upward.insert((own.clone(), target.clone()));
                } else {
                    problems.push(format!(
                        "host/engine/src/{rel_text}.rs:{line}: `{own}` ({}) uses `{target}` ({}), a layer above",
                        LAYERS[own_layer].0, LAYERS[layer].0
                    ));
                }
            }
        }
    }
    for (a, b, why) in UPWARD_STILL {
        if !upward.contains(&(a.to_string(), b.to_string())) {
            problems.push(format!(
                "`{a}` no longer uses `{b}` ({why}): remove it from UPWARD_STILL"
            ));
        }
    }
    assert!(problems.is_empty(), "layers:\n{}", problems.join("\n"));
}

/// The import scanner resolves `crate::` and `super::` paths to their modules.
#[test]
fn the_layer_scanner_reads_paths() {
    let got = imports(
        &["runs", "replay", "stream"],
        "use crate::spec::ReplaySpec;\nuse super::report;\nlet x = super::super::output(r);\n// crate::summary\n",
    );
    assert_eq!(
        got,
        [
            (1, "spec".to_string()),
            (2, "runs/replay".to_string()),
            (3, "render".to_string())
        ]
    );
    assert_eq!(
        imports(&["summary"], "impl crate::runs::Report for S {}"),
        [(1, "render".to_string())]
    );
}

/// The command line is the binary's: no library crate depends on clap, and none parses a
/// command line or names a clap type (`try_parse_from` is only in `host/src`).
#[test]
fn only_the_binary_parses_a_command_line() {
    let host = Path::new(env!("CARGO_MANIFEST_DIR"));
    let mut problems = Vec::new();
    for lib in [
        "engine",
        "campaigns",
        "log",
        "fmu",
        "fe",
        "vehicle",
        "../models",
        "../firmware",
    ] {
        let dir = host.join(lib);
        let manifest: toml::Table = std::fs::read_to_string(dir.join("Cargo.toml"))
            .expect("a manifest")
            .parse()
            .expect("toml");
        let deps = manifest.get("dependencies").and_then(toml::Value::as_table);
        assert!(deps.is_some(), "{lib}: no [dependencies]");
        if deps.is_some_and(|d| d.contains_key("clap")) {
            problems.push(format!("host/{lib}/Cargo.toml depends on clap"));
        }
        let mut files = Vec::new();
        rust_files(&dir.join("src"), &mut files);
        assert!(!files.is_empty(), "{lib}: no sources");
        for f in files {
            let text = std::fs::read_to_string(&f).expect("read");
            for (i, line) in text.lines().enumerate() {
                let code = code_of(line);
                if code.contains("try_parse_from") || code.contains("clap::") {
                    problems.push(format!("{}:{}: {}", f.display(), i + 1, line.trim()));
                }
            }
        }
    }
    assert!(
        problems.is_empty(),
        "the command line outside the binary:\n{}",
        problems.join("\n")
    );
}

/// `unsafe` code is in one folder of the workspace: the FMU's C ABIs (`host/fmu/src/ffi/`,
/// which reads the importer's pointers). Every other crate forbids it by the workspace's lints;
/// recd-fmu, whose lints are its own, denies it at its root and allows it in that module only.
#[test]
fn unsafe_code_is_only_in_the_fmu_s_c_abi() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let mut problems = Vec::new();
    for dir in [
        "host/src",
        "host/engine/src",
        "host/campaigns/src",
        "host/log/src",
        "host/fmu/src",
        "host/fe/src",
        "host/vehicle/src",
        "models/src",
        "firmware/src",
        "hil-tests/src",
        "xtask/src",
    ] {
        let mut files = Vec::new();
        rust_files(&root.join(dir), &mut files);
        for f in files {
            if f.parent().is_some_and(|d| d.ends_with("host/fmu/src/ffi")) {
                continue;
            }
            let text = std::fs::read_to_string(&f).expect("read");
            for (i, line) in text.lines().enumerate() {
                let code = code_of(line);
                if code
                    .split(|c: char| !c.is_alphanumeric() && c != '_')
                    .any(|w| w == "unsafe")
                {
                    problems.push(format!("{}:{}: {}", f.display(), i + 1, line.trim()));
                }
            }
        }
    }
    let fmu_root = std::fs::read_to_string(root.join("host/fmu/src/lib.rs")).expect("lib.rs");
    assert!(
        fmu_root.contains("#![deny(unsafe_code)]"),
        "recd-fmu's root denies unsafe code"
    );
    assert!(
        problems.is_empty(),
        "unsafe outside host/fmu/src/ffi/:\n{}",
        problems.join("\n")
    );
}
