//! Links the firmware into a `no_std` crate that owns the panic handler (see Cargo.toml).
#![no_std]

use core::panic::PanicInfo;

/// Touches the core so that it is really compiled in.
pub fn tick_once(now_us: u64) -> usize {
    let cfg = firmware::Config {
        damper: firmware::DamperConstants {
            k_e_vs_per_m: 180.0,
            r_i_ohm: 16.7,
            c_iron_ns_per_m: 560.0,
            inductance_h: 7.5e-3,
        },
        reference: firmware::ReferenceCurve {
            c1_ns_per_m: 4100.0,
            blow_off_mps: 0.2,
            c2_ns_per_m: 1860.0,
            c3_ns_per_m: 615.0,
        },
        limits: firmware::Limits::default(),
        corner: firmware::Corner::default(),
    };
    let mut fw = firmware::Firmware::new(cfg);
    fw.tick(now_us).len()
}

#[panic_handler]
fn panic(_info: &PanicInfo) -> ! {
    loop {}
}
