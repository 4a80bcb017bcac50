//! Runs N firmware ticks over the bench fixture: the subject of the callgrind instruction count
//! (`valgrind --tool=callgrind target/release/examples/tick_loop N`; the difference between
//! N = 20000 and N = 10000, divided by 10000, is the cost of one tick without the setup).

#[path = "../benches/fixture/mod.rs"]
mod fixture;

fn main() {
    let n: usize = std::env::args()
        .nth(1)
        .and_then(|a| a.parse().ok())
        .unwrap_or(10_000);
    let frames = fixture::cycle();
    let mut fw = firmware::Firmware::new(fixture::config());
    let mut sent = 0usize;
    for k in 0..n {
        sent += fw.step(k as u64 * 1000, &frames[k % fixture::CYCLE]).len();
    }
    println!(
        "{n} ticks, {sent} frames, state {:?}, faults {:?}",
        fw.state(),
        fw.faults()
    );
}
