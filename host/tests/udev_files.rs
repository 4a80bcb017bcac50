//! Syntax of the bench bring-up files in `udev/` (udev rules, systemd-networkd .network/.link),
//! and that they set what the protocol needs: 1 Mbit/s, bus-off recovery, a transmit queue.

use std::collections::BTreeMap;

fn udev(name: &str) -> String {
    std::fs::read_to_string(format!("{}/../udev/{name}", env!("CARGO_MANIFEST_DIR"))).expect("file")
}

/// Splits a rule line on commas that are outside double quotes.
fn tokens(line: &str) -> Vec<String> {
    let (mut out, mut cur, mut quoted) = (Vec::new(), String::new(), false);
    for c in line.chars() {
        match c {
            '"' => {
                quoted = !quoted;
                cur.push(c);
            }
            ',' if !quoted => out.push(std::mem::take(&mut cur).trim().to_string()),
            _ => cur.push(c),
        }
    }
    assert!(!quoted, "unbalanced quotes: {line}");
    out.push(cur.trim().to_string());
    out
}

#[test]
fn udev_rules_are_well_formed() {
    let text = udev("80-recd-can.rules");
    let match_keys = ["SUBSYSTEM", "ACTION", "DRIVERS", "KERNEL"];
    let mut rules = 0;
    for (n, line) in text.lines().enumerate() {
        let line = line.trim();
        if line.is_empty() || line.starts_with('#') {
            continue;
        }
        rules += 1;
        let mut has_name = false;
        for tok in tokens(line) {
            let (key, op, value) = ["==", "!=", "+=", ":=", "="]
                .iter()
                .find_map(|op| tok.split_once(op).map(|(k, v)| (k.trim(), *op, v.trim())))
                .unwrap_or_else(|| panic!("line {}: `{tok}` has no operator", n + 1));
            assert!(
                value.len() >= 2 && value.starts_with('"') && value.ends_with('"'),
                "line {}: value of {key} not quoted",
                n + 1
            );
            let attr = key.strip_prefix("ATTRS{").and_then(|k| k.strip_suffix('}'));
            match (key, op) {
                (k, "==" | "!=") if match_keys.contains(&k) || attr.is_some() => {}
                ("NAME", "=" | ":=") => {
                    has_name = true;
                    let name = value.trim_matches('"');
                    assert!(
                        !name.is_empty()
                            && name.len() <= 15
                            && name.bytes().all(|b| b.is_ascii_alphanumeric() || b == b'_'),
                        "line {}: bad interface name {name}",
                        n + 1
                    );
                }
                _ => panic!(
                    "line {}: `{key}{op}` is not a match or assignment udev knows here",
                    n + 1
                ),
            }
            if let Some(a) = attr {
                assert!(
                    ["idVendor", "idProduct", "serial"].contains(&a),
                    "line {}: attribute {a}",
                    n + 1
                );
            }
        }
        assert!(has_name, "line {}: the rule names nothing", n + 1);
    }
    assert!(rules >= 3, "rules for gs_usb, PEAK and Kvaser");
    for driver in ["gs_usb", "peak_usb", "kvaser_usb"] {
        assert!(text.contains(&format!("DRIVERS==\"{driver}\"")), "{driver}");
    }
}

fn ini(name: &str) -> BTreeMap<String, BTreeMap<String, String>> {
    let mut out: BTreeMap<String, BTreeMap<String, String>> = BTreeMap::new();
    let mut section = None;
    for (n, line) in udev(name).lines().enumerate() {
        let line = line.trim();
        if line.is_empty() || line.starts_with('#') || line.starts_with(';') {
            continue;
        }
        if let Some(s) = line.strip_prefix('[').and_then(|l| l.strip_suffix(']')) {
            section = Some(s.to_string());
            out.entry(s.to_string()).or_default();
            continue;
        }
        let (k, v) = line
            .split_once('=')
            .unwrap_or_else(|| panic!("{name}:{}: not KEY=VALUE", n + 1));
        let s = section
            .clone()
            .unwrap_or_else(|| panic!("{name}:{}: key outside a section", n + 1));
        out.entry(s)
            .or_default()
            .insert(k.trim().to_string(), v.trim().to_string());
    }
    out
}

#[test]
fn networkd_files_set_bitrate_recovery_and_queue() {
    let net = ini("80-recd-can.network");
    let allowed: [(&str, &[&str]); 2] = [
        ("Match", &["Name"]),
        (
            "CAN",
            &["BitRate", "SamplePoint", "RestartSec", "BusErrorReporting"],
        ),
    ];
    for (section, keys) in &net {
        let known = allowed
            .iter()
            .find(|(s, _)| s == section)
            .unwrap_or_else(|| panic!("unknown section [{section}]"));
        for k in keys.keys() {
            assert!(
                known.1.contains(&k.as_str()),
                "[{section}] {k} is not a key this file may use"
            );
        }
    }
    let can = &net["CAN"];
    let bitrate = can["BitRate"]
        .strip_suffix('M')
        .map(|m| m.parse::<f64>().expect("number") * 1e6)
        .unwrap_or_else(|| can["BitRate"].parse().expect("number"));
    assert_eq!(bitrate, 1_000_000.0);
    let restart_ms: f64 = can["RestartSec"]
        .strip_suffix("ms")
        .expect("ms")
        .parse()
        .expect("number");
    assert!(restart_ms > 0.0 && restart_ms <= 1000.0);
    let sp: f64 = can["SamplePoint"]
        .strip_suffix('%')
        .expect("%")
        .parse()
        .expect("number");
    assert!((50.0..=95.0).contains(&sp));
    assert!(["yes", "no"].contains(&can["BusErrorReporting"].as_str()));
    let link = ini("80-recd-can.link");
    assert_eq!(link.keys().cloned().collect::<Vec<_>>(), ["Link", "Match"]);
    let q: u32 = link["Link"]["TransmitQueueLength"].parse().expect("number");
    assert!(q >= 100);
    // The same interface names in the rules, the .network and the .link file.
    let rules = udev("80-recd-can.rules");
    for name in net["Match"]["Name"]
        .split_whitespace()
        .chain(link["Match"]["OriginalName"].split_whitespace())
    {
        assert!(
            rules.contains(&format!("NAME=\"{name}\"")),
            "{name} is not named by the rules"
        );
    }
}
