//! Links the firmware into a `no_std` crate that owns the panic handler (see Cargo.toml).
#![no_std]

use core::panic::PanicInfo;

/// Touches the core so that it is really compiled in.
pub fn tick_once(now_us: u64) -> usize {
    let cfg = firmware::Config::example();
    let mut fw = firmware::Firmware::new(cfg);
    fw.tick(now_us).len()
}

#[panic_handler]
fn panic(_info: &PanicInfo) -> ! {
    loop {}
}
