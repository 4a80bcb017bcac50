//! The CAN protocol of docs/contract.md §3: the one definition of every frame, used by the firmware
//! and the host alike. Classic CAN 2.0A, 8-byte payloads, little-endian signals.
//!
//! Every frame carries the E2E trailer: byte 6 bits 0–3 an alive counter (+1 mod 16 per frame of
//! that ID), bits 4–7 defined per frame; byte 7 the CRC-8/SAE-J1850 over
//! `[id & 0xFF, id >> 8, byte0 … byte6]` (AUTOSAR E2E profile 1 style, the CAN ID as data ID).
//!
//! `corner` (0–3) is added to the base ID of the damper frames (0x100–0x220) so four dampers can
//! share a bus. **Choice made here:** the rig frames (0x300, 0x301) are not offset by the corner:
//! `0x300 + 1` would collide with `0x301`, and the rig belongs on its own bus
//! (docs/contract.md §3.6).
//!
//! Decoding never panics: every field is range-checked and reserved bytes must be zero.
//!
//! **SIM_CLOCK (0x230 + corner), simulation only (docs/contract.md §3.5).** In a lockstep run the
//! host announces the simulation time on the bus every tick, as ROS 2 publishes `/clock` for
//! `use_sim_time` (or CARLA's synchronous mode ticks its world): bytes 0–5 the simulation time
//! in µs (u48, little-endian; 8.9 years), byte 6 bit 4 *end of simulation*, the E2E trailer as on
//! every frame. It is the **last** frame of the sender's part of a tick: a receiver steps its
//! own tick at that time, on everything received since its previous tick (the firmware, see
//! [`crate::driver`]; `recd rig-sim`'s stage). A frame with the end flag closes the run and is
//! not a tick. A real bench (or `recd sim --realtime`) sends no SIM_CLOCK, and a firmware that
//! was not started for lockstep counts one as unexpected and ignores it: it ticks on the samples
//! and keeps its own clock (a build without the `sim-clock` feature has no other mode). The clock frame is not part of the damper's real traffic: `recd`
//! reports the bus load without it, and its share apart.

use crate::crc;

/// An 11-bit standard CAN identifier (validated, as `embedded_can::StandardId`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct CanId(u16);

impl CanId {
    /// `Some` for `raw ≤ 0x7FF`.
    pub const fn new(raw: u16) -> Option<Self> {
        if raw <= 0x7FF {
            Some(Self(raw))
        } else {
            None
        }
    }

    /// The raw identifier.
    pub const fn raw(self) -> u16 {
        self.0
    }
}

/// A damper corner 0–3 (front left, front right, rear left, rear right by convention).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct Corner(u8);

impl Corner {
    /// `Some` for 0–3.
    pub const fn new(raw: u8) -> Option<Self> {
        if raw <= 3 {
            Some(Self(raw))
        } else {
            None
        }
    }

    /// The corner number.
    pub const fn raw(self) -> u8 {
        self.0
    }
}

/// A classic CAN data frame (what goes on the wire, and what an `embedded_can` driver carries).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct Frame {
    /// Identifier.
    pub id: CanId,
    /// Data length code, 0–8.
    pub len: u8,
    /// Payload; bytes past `len` are zero.
    pub data: [u8; 8],
}

impl Frame {
    /// A frame with payload `data` (at most 8 bytes).
    pub fn new(id: CanId, data: &[u8]) -> Option<Self> {
        if data.len() > 8 {
            return None;
        }
        let mut buf = [0u8; 8];
        buf[..data.len()].copy_from_slice(data);
        Some(Self {
            id,
            len: data.len() as u8,
            data: buf,
        })
    }

    /// The payload bytes.
    pub fn payload(&self) -> &[u8] {
        &self.data[..usize::from(self.len.min(8))]
    }
}

/// Base identifiers (corner 0).
pub mod id {
    /// LOAD_COMMAND, firmware → power stage, 1 ms.
    pub const LOAD_COMMAND: u16 = 0x100;
    /// PHASE_VOLTAGE, power stage → firmware, 1 ms.
    pub const PHASE_VOLTAGE: u16 = 0x110;
    /// PHASE_CURRENT, power stage → firmware, 1 ms.
    pub const PHASE_CURRENT: u16 = 0x120;
    /// HOST_CONTROL, host → firmware, 10 ms.
    pub const HOST_CONTROL: u16 = 0x200;
    /// FW_STATUS, firmware → host, 10 ms.
    pub const FW_STATUS: u16 = 0x210;
    /// STAGE_STATUS, power stage → firmware, 100 ms.
    pub const STAGE_STATUS: u16 = 0x220;
    /// RIG_SETPOINT, host → rig, 1 ms (not offset by the corner).
    pub const RIG_SETPOINT: u16 = 0x300;
    /// RIG_FEEDBACK, rig → host, 1 ms (not offset by the corner).
    pub const RIG_FEEDBACK: u16 = 0x301;
    /// SIM_CLOCK, lockstep host → firmware (and the simulated rig), 1 ms, simulation only.
    pub const SIM_CLOCK: u16 = 0x230;
}

/// The frame kinds of docs/contract.md §3.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Kind {
    /// 0x100.
    LoadCommand,
    /// 0x110.
    PhaseVoltage,
    /// 0x120.
    PhaseCurrent,
    /// 0x200.
    HostControl,
    /// 0x210.
    FwStatus,
    /// 0x220.
    StageStatus,
    /// 0x300.
    RigSetpoint,
    /// 0x301.
    RigFeedback,
    /// 0x230 (simulation only).
    SimClock,
}

impl Kind {
    /// All kinds.
    pub const ALL: [Kind; 9] = [
        Kind::LoadCommand,
        Kind::PhaseVoltage,
        Kind::PhaseCurrent,
        Kind::HostControl,
        Kind::FwStatus,
        Kind::StageStatus,
        Kind::RigSetpoint,
        Kind::RigFeedback,
        Kind::SimClock,
    ];

    /// Base identifier.
    pub const fn base_id(self) -> u16 {
        match self {
            Kind::LoadCommand => id::LOAD_COMMAND,
            Kind::PhaseVoltage => id::PHASE_VOLTAGE,
            Kind::PhaseCurrent => id::PHASE_CURRENT,
            Kind::HostControl => id::HOST_CONTROL,
            Kind::FwStatus => id::FW_STATUS,
            Kind::StageStatus => id::STAGE_STATUS,
            Kind::RigSetpoint => id::RIG_SETPOINT,
            Kind::RigFeedback => id::RIG_FEEDBACK,
            Kind::SimClock => id::SIM_CLOCK,
        }
    }

    /// Whether the corner is added to the base ID.
    pub const fn per_corner(self) -> bool {
        !matches!(self, Kind::RigSetpoint | Kind::RigFeedback)
    }

    /// The identifier for `corner`.
    pub const fn id(self, corner: Corner) -> CanId {
        let raw = if self.per_corner() {
            self.base_id() + corner.raw() as u16
        } else {
            self.base_id()
        };
        CanId(raw)
    }

    /// The kind of an identifier on `corner`'s bus, if it is one of ours.
    pub fn from_id(id: CanId, corner: Corner) -> Option<Kind> {
        Kind::ALL.into_iter().find(|k| k.id(corner) == id)
    }

    /// Nominal period, µs.
    pub const fn period_us(self) -> u64 {
        match self {
            Kind::HostControl | Kind::FwStatus => 10_000,
            Kind::StageStatus => 100_000,
            _ => 1_000,
        }
    }

    /// The frame's name as in docs/contract.md §3 and the DBC file.
    pub const fn name(self) -> &'static str {
        match self {
            Kind::LoadCommand => "LOAD_COMMAND",
            Kind::PhaseVoltage => "PHASE_VOLTAGE",
            Kind::PhaseCurrent => "PHASE_CURRENT",
            Kind::HostControl => "HOST_CONTROL",
            Kind::FwStatus => "FW_STATUS",
            Kind::StageStatus => "STAGE_STATUS",
            Kind::RigSetpoint => "RIG_SETPOINT",
            Kind::RigFeedback => "RIG_FEEDBACK",
            Kind::SimClock => "SIM_CLOCK",
        }
    }

    /// Whether the firmware takes this kind in (the host, the stage and a lockstep clock send
    /// it); the firmware itself sends LOAD_COMMAND and FW_STATUS; the rig frames are not its.
    pub const fn firmware_input(self) -> bool {
        matches!(
            self,
            Kind::PhaseVoltage
                | Kind::PhaseCurrent
                | Kind::HostControl
                | Kind::StageStatus
                | Kind::SimClock
        )
    }

    /// Whether the firmware sends this kind: LOAD_COMMAND and FW_STATUS (what a host takes in
    /// from it, and what a replay compares).
    pub const fn firmware_output(self) -> bool {
        matches!(self, Kind::LoadCommand | Kind::FwStatus)
    }
}

/// The E2E alive counter a sender keeps per identifier: 0–15, +1 mod 16 per frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub struct AliveCounter(u8);

impl AliveCounter {
    /// The value for the next frame; advances the counter.
    pub fn advance(&mut self) -> u8 {
        let c = self.0;
        self.0 = (c + 1) & 0x0F;
        c
    }

    /// The value for the next frame, without advancing (a sender whose counter is stuck).
    pub const fn peek(self) -> u8 {
        self.0
    }
}

/// A per-phase load resistance on the wire: u16, 0.01 Ω/bit, 0 = short, 0xFFFF = open.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub struct LoadResistance(u16);

impl LoadResistance {
    /// Short circuit (maximum damping, the fail-safe value).
    pub const SHORT: Self = Self(0);
    /// Open circuit.
    pub const OPEN: Self = Self(0xFFFF);
    /// Largest finite resistance, 655.34 Ω.
    pub const MAX_FINITE: Self = Self(0xFFFE);

    /// From the raw wire value (every value is meaningful).
    pub const fn from_raw(raw: u16) -> Self {
        Self(raw)
    }

    /// The raw wire value.
    pub const fn raw(self) -> u16 {
        self.0
    }

    /// From ohms: rounded to 0.01 Ω; `+∞` is open; finite values above 655.34 Ω saturate to
    /// 655.34 Ω; negative values and NaN are short circuit (the safe side).
    pub fn from_ohm(ohm: f32) -> Self {
        if ohm == f32::INFINITY {
            return Self::OPEN;
        }
        if ohm.is_nan() || ohm <= 0.0 {
            return Self::SHORT;
        }
        let raw = ohm * 100.0 + 0.5;
        if raw >= 65534.0 {
            Self::MAX_FINITE
        } else {
            Self(raw as u16)
        }
    }

    /// In ohms (`+∞` for open).
    pub fn ohm(self) -> f32 {
        if self == Self::OPEN {
            f32::INFINITY
        } else {
            f32::from(self.0) * 0.01
        }
    }

    /// Whether this is a short circuit.
    pub const fn is_short(self) -> bool {
        self.0 == 0
    }
}

/// Firmware state as carried in LOAD_COMMAND and FW_STATUS.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub enum WireState {
    /// 0.
    #[default]
    Boot = 0,
    /// 1.
    Standby = 1,
    /// 2.
    Active = 2,
    /// 3.
    Fault = 3,
}

impl WireState {
    /// From the wire value.
    pub const fn from_raw(raw: u8) -> Option<Self> {
        match raw {
            0 => Some(Self::Boot),
            1 => Some(Self::Standby),
            2 => Some(Self::Active),
            3 => Some(Self::Fault),
            _ => None,
        }
    }
}

/// Controller mode requested in HOST_CONTROL.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub enum WireMode {
    /// 0: no control, short circuit.
    #[default]
    Standby = 0,
    /// 1: track the hydraulic reference curve.
    Comfort = 1,
    /// 2: `R_L = R_i`.
    Harvest = 2,
    /// 3: weighted blend of comfort and harvest.
    Blend = 3,
    /// 4: skyhook on the body velocity.
    Skyhook = 4,
}

impl WireMode {
    /// From the wire value.
    pub const fn from_raw(raw: u8) -> Option<Self> {
        match raw {
            0 => Some(Self::Standby),
            1 => Some(Self::Comfort),
            2 => Some(Self::Harvest),
            3 => Some(Self::Blend),
            4 => Some(Self::Skyhook),
            _ => None,
        }
    }
}

/// LOAD_COMMAND (0x100).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub struct LoadCommand {
    /// Per-phase load a, b, c.
    pub load: [LoadResistance; 3],
    /// The firmware's state (byte 6 high nibble).
    pub state: WireState,
}

/// PHASE_VOLTAGE (0x110): terminal voltages, i16, 0.02 V/bit.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub struct PhaseVoltage {
    /// Raw counts a, b, c.
    pub raw: [i16; 3],
    /// ADC saturated (byte 6 bit 4).
    pub saturated: bool,
}

/// Volts per count of PHASE_VOLTAGE.
pub const VOLT_PER_BIT: f32 = 0.02;
/// Amperes per count of PHASE_CURRENT.
pub const AMP_PER_BIT: f32 = 0.001;

/// Rounds and saturates to i16; the flag tells whether it saturated.
fn to_i16(x: f32) -> (i16, bool) {
    if x.is_nan() {
        return (0, true);
    }
    let r = if x >= 0.0 { x + 0.5 } else { x - 0.5 };
    if r >= 32767.0 {
        (i16::MAX, true)
    } else if r <= -32768.0 {
        (i16::MIN, true)
    } else {
        (r as i16, false)
    }
}

impl PhaseVoltage {
    /// From volts; values beyond the i16 range saturate and set the flag.
    pub fn from_volts(volts: [f32; 3]) -> Self {
        let mut out = Self::default();
        for (r, v) in out.raw.iter_mut().zip(volts) {
            let (x, sat) = to_i16(v / VOLT_PER_BIT);
            *r = x;
            out.saturated |= sat;
        }
        out
    }

    /// In volts.
    pub fn volts(&self) -> [f32; 3] {
        self.raw.map(|r| f32::from(r) * VOLT_PER_BIT)
    }
}

/// PHASE_CURRENT (0x120): currents, i16, 1 mA/bit.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub struct PhaseCurrent {
    /// Raw counts a, b, c.
    pub raw: [i16; 3],
    /// ADC saturated (byte 6 bit 4).
    pub saturated: bool,
}

impl PhaseCurrent {
    /// From amperes; values beyond the i16 range saturate and set the flag.
    pub fn from_amps(amps: [f32; 3]) -> Self {
        let mut out = Self::default();
        for (r, a) in out.raw.iter_mut().zip(amps) {
            let (x, sat) = to_i16(a / AMP_PER_BIT);
            *r = x;
            out.saturated |= sat;
        }
        out
    }

    /// In amperes.
    pub fn amps(&self) -> [f32; 3] {
        self.raw.map(|r| f32::from(r) * AMP_PER_BIT)
    }
}

/// HOST_CONTROL (0x200).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub struct HostControl {
    /// Requested mode.
    pub mode: WireMode,
    /// Blend weight, 0–255 → 0–1.
    pub blend_weight: u8,
    /// Body velocity, 1 mm/s/bit (for skyhook).
    pub body_velocity_mmps: i16,
    /// Enable (byte 4 bit 0).
    pub enable: bool,
    /// Fault reset request (byte 4 bit 1).
    pub fault_reset: bool,
}

/// FW_STATUS (0x210).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub struct FwStatus {
    /// State.
    pub state: WireState,
    /// Latched fault flags.
    pub faults: u16,
    /// Estimated piston velocity, 1 mm/s/bit.
    pub velocity_mmps: i16,
    /// Estimated load power, 0.5 W/bit.
    pub load_power_half_w: u8,
}

/// STAGE_STATUS (0x220).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub struct StageStatus {
    /// Coil temperature, 0.1 °C/bit.
    pub coil_temp_decidegc: i16,
    /// DC-link voltage, 0.1 V/bit.
    pub dc_link_decivolt: u16,
    /// The stage's own short circuit is active (byte 4 bit 0).
    pub hardware_short: bool,
}

/// RIG_SETPOINT (0x300).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub struct RigSetpoint {
    /// Displacement, 1 µm/bit.
    pub displacement_um: i32,
    /// Velocity, 1 mm/s/bit.
    pub velocity_mmps: i16,
}

/// RIG_FEEDBACK (0x301).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub struct RigFeedback {
    /// Force, 1 N/bit.
    pub force_n: i16,
    /// Displacement, 1 µm/bit.
    pub displacement_um: i32,
}

/// Metres per count of the RIG_SETPOINT and RIG_FEEDBACK displacement.
pub const METRE_PER_BIT: f32 = 1e-6;
/// Metres per second per count of the RIG_SETPOINT velocity.
pub const MPS_PER_BIT: f32 = 1e-3;
/// Newtons per count of the RIG_FEEDBACK force.
pub const NEWTON_PER_BIT: f32 = 1.0;

/// Rounds and saturates to i32 (NaN is 0).
fn to_i32(x: f32) -> i32 {
    if x.is_nan() {
        return 0;
    }
    let r = if x >= 0.0 { x + 0.5 } else { x - 0.5 };
    // `as` saturates at the i32 range.
    r as i32
}

impl RigSetpoint {
    /// From metres and metres per second (rounded to the wire's resolution; saturating).
    pub fn from_si(displacement_m: f32, velocity_mps: f32) -> Self {
        Self {
            displacement_um: to_i32(displacement_m / METRE_PER_BIT),
            velocity_mmps: to_i16(velocity_mps / MPS_PER_BIT).0,
        }
    }

    /// Displacement, m.
    pub fn displacement_m(&self) -> f32 {
        self.displacement_um as f32 * METRE_PER_BIT
    }

    /// Velocity, m/s.
    pub fn velocity_mps(&self) -> f32 {
        f32::from(self.velocity_mmps) * MPS_PER_BIT
    }
}

impl RigFeedback {
    /// From newtons and metres (rounded to the wire's resolution; saturating).
    pub fn from_si(force_n: f32, displacement_m: f32) -> Self {
        Self {
            force_n: to_i16(force_n / NEWTON_PER_BIT).0,
            displacement_um: to_i32(displacement_m / METRE_PER_BIT),
        }
    }

    /// Force, N.
    pub fn force(&self) -> f32 {
        f32::from(self.force_n) * NEWTON_PER_BIT
    }

    /// Displacement, m.
    pub fn displacement_m(&self) -> f32 {
        self.displacement_um as f32 * METRE_PER_BIT
    }
}

/// SIM_CLOCK (0x230, simulation only): the lockstep simulation time.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub struct SimClock {
    /// Simulation time, µs (the wire carries 48 bits: larger values saturate at
    /// [`SIM_TIME_MAX_US`]).
    pub time_us: u64,
    /// The simulation ends with this frame (byte 6 bit 4): it is not a tick.
    pub end: bool,
}

/// Largest simulation time SIM_CLOCK carries, µs (2⁴⁸ − 1, 8.9 years).
pub const SIM_TIME_MAX_US: u64 = (1 << 48) - 1;

/// Any message of the protocol.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Message {
    /// 0x100.
    LoadCommand(LoadCommand),
    /// 0x110.
    PhaseVoltage(PhaseVoltage),
    /// 0x120.
    PhaseCurrent(PhaseCurrent),
    /// 0x200.
    HostControl(HostControl),
    /// 0x210.
    FwStatus(FwStatus),
    /// 0x220.
    StageStatus(StageStatus),
    /// 0x300.
    RigSetpoint(RigSetpoint),
    /// 0x301.
    RigFeedback(RigFeedback),
    /// 0x230.
    SimClock(SimClock),
}

impl Message {
    /// The kind of this message.
    pub const fn kind(&self) -> Kind {
        match self {
            Message::LoadCommand(_) => Kind::LoadCommand,
            Message::PhaseVoltage(_) => Kind::PhaseVoltage,
            Message::PhaseCurrent(_) => Kind::PhaseCurrent,
            Message::HostControl(_) => Kind::HostControl,
            Message::FwStatus(_) => Kind::FwStatus,
            Message::StageStatus(_) => Kind::StageStatus,
            Message::RigSetpoint(_) => Kind::RigSetpoint,
            Message::RigFeedback(_) => Kind::RigFeedback,
            Message::SimClock(_) => Kind::SimClock,
        }
    }
}

/// Why a frame was not accepted.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum DecodeError {
    /// Not one of this corner's identifiers.
    UnknownId,
    /// DLC is not 8.
    WrongLength,
    /// The CRC does not match.
    BadCrc,
    /// A field holds a value outside its range (mode, state), or a reserved bit/byte is set.
    OutOfRange,
}

/// A decoded frame with its E2E counter.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct Decoded {
    /// The message.
    pub message: Message,
    /// Alive counter 0–15.
    pub counter: u8,
}

/// A decoded frame in the text form of the golden candump vectors' `.expect` file
/// (`firmware/tests/golden/`): `corner=C KIND field=raw … counter=N`, raw integer fields only, so
/// that it reads the same on every target (the host, and the Cortex-M4 in `firmware/cortex-m4`).
#[derive(Debug, Clone, Copy)]
pub struct Described<'a> {
    /// The frame's content.
    pub decoded: &'a Decoded,
    /// The corner it was decoded for.
    pub corner: Corner,
}

impl core::fmt::Display for Described<'_> {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        let b = u8::from;
        write!(f, "corner={} ", self.corner.raw())?;
        match &self.decoded.message {
            Message::LoadCommand(c) => {
                let [a, b2, c2] = c.load.map(|r| r.raw());
                write!(
                    f,
                    "LOAD_COMMAND load_raw=[{a}, {b2}, {c2}] state={}",
                    c.state as u8
                )
            }
            Message::PhaseVoltage(v) => {
                let [a, b2, c2] = v.raw;
                write!(
                    f,
                    "PHASE_VOLTAGE raw=[{a}, {b2}, {c2}] saturated={}",
                    b(v.saturated)
                )
            }
            Message::PhaseCurrent(i) => {
                let [a, b2, c2] = i.raw;
                write!(
                    f,
                    "PHASE_CURRENT raw=[{a}, {b2}, {c2}] saturated={}",
                    b(i.saturated)
                )
            }
            Message::HostControl(h) => write!(
                f,
                "HOST_CONTROL mode={} blend_weight={} body_velocity_mmps={} enable={} fault_reset={}",
                h.mode as u8,
                h.blend_weight,
                h.body_velocity_mmps,
                b(h.enable),
                b(h.fault_reset)
            ),
            Message::FwStatus(s) => write!(
                f,
                "FW_STATUS state={} faults={} velocity_mmps={} load_power_half_w={}",
                s.state as u8, s.faults, s.velocity_mmps, s.load_power_half_w
            ),
            Message::StageStatus(s) => write!(
                f,
                "STAGE_STATUS coil_temp_decidegc={} dc_link_decivolt={} hardware_short={}",
                s.coil_temp_decidegc,
                s.dc_link_decivolt,
                b(s.hardware_short)
            ),
            Message::RigSetpoint(r) => write!(
                f,
                "RIG_SETPOINT displacement_um={} velocity_mmps={}",
                r.displacement_um, r.velocity_mmps
            ),
            Message::RigFeedback(r) => write!(
                f,
                "RIG_FEEDBACK force_n={} displacement_um={}",
                r.force_n, r.displacement_um
            ),
            Message::SimClock(c) => {
                write!(f, "SIM_CLOCK time_us={} end={}", c.time_us, b(c.end))
            }
        }?;
        write!(f, " counter={}", self.decoded.counter)
    }
}

fn crc_of(id: CanId, first7: &[u8]) -> u8 {
    let raw = id.raw();
    let c = crc::update(0xFF, &[(raw & 0xFF) as u8, (raw >> 8) as u8]);
    crc::update(c, first7) ^ 0xFF
}

fn le16(b: &[u8; 8], i: usize) -> u16 {
    u16::from_le_bytes([b[i], b[i + 1]])
}

fn le32(b: &[u8; 8], i: usize) -> u32 {
    u32::from_le_bytes([b[i], b[i + 1], b[i + 2], b[i + 3]])
}

/// Encodes `message` for `corner` with alive counter `counter` (mod 16).
pub fn encode(message: &Message, corner: Corner, counter: u8) -> Frame {
    let mut d = [0u8; 8];
    let mut high = 0u8;
    let put16 = |d: &mut [u8; 8], i: usize, v: u16| d[i..i + 2].copy_from_slice(&v.to_le_bytes());
    match message {
        Message::LoadCommand(m) => {
            for (p, r) in m.load.iter().enumerate() {
                put16(&mut d, 2 * p, r.raw());
            }
            high = m.state as u8;
        }
        Message::PhaseVoltage(m) => {
            for (p, r) in m.raw.iter().enumerate() {
                put16(&mut d, 2 * p, *r as u16);
            }
            high = u8::from(m.saturated);
        }
        Message::PhaseCurrent(m) => {
            for (p, r) in m.raw.iter().enumerate() {
                put16(&mut d, 2 * p, *r as u16);
            }
            high = u8::from(m.saturated);
        }
        Message::HostControl(m) => {
            d[0] = m.mode as u8;
            d[1] = m.blend_weight;
            put16(&mut d, 2, m.body_velocity_mmps as u16);
            d[4] = u8::from(m.enable) | (u8::from(m.fault_reset) << 1);
        }
        Message::FwStatus(m) => {
            d[0] = m.state as u8;
            put16(&mut d, 1, m.faults);
            put16(&mut d, 3, m.velocity_mmps as u16);
            d[5] = m.load_power_half_w;
        }
        Message::StageStatus(m) => {
            put16(&mut d, 0, m.coil_temp_decidegc as u16);
            put16(&mut d, 2, m.dc_link_decivolt);
            d[4] = u8::from(m.hardware_short);
        }
        Message::RigSetpoint(m) => {
            d[0..4].copy_from_slice(&m.displacement_um.to_le_bytes());
            put16(&mut d, 4, m.velocity_mmps as u16);
        }
        Message::RigFeedback(m) => {
            put16(&mut d, 0, m.force_n as u16);
            d[2..6].copy_from_slice(&m.displacement_um.to_le_bytes());
        }
        Message::SimClock(m) => {
            d[0..6].copy_from_slice(&m.time_us.min(SIM_TIME_MAX_US).to_le_bytes()[..6]);
            high = u8::from(m.end);
        }
    }
    let id = message.kind().id(corner);
    d[6] = (high << 4) | (counter & 0x0F);
    d[7] = crc_of(id, &d[..7]);
    Frame {
        id,
        len: 8,
        data: d,
    }
}

/// Decodes a frame addressed to `corner`: identifier, length, CRC, then every field's range.
pub fn decode(frame: &Frame, corner: Corner) -> Result<Decoded, DecodeError> {
    let kind = Kind::from_id(frame.id, corner).ok_or(DecodeError::UnknownId)?;
    if frame.len != 8 {
        return Err(DecodeError::WrongLength);
    }
    let d = &frame.data;
    if crc_of(frame.id, &d[..7]) != d[7] {
        return Err(DecodeError::BadCrc);
    }
    let counter = d[6] & 0x0F;
    let high = d[6] >> 4;
    let flag = |high: u8| -> Result<bool, DecodeError> {
        match high {
            0 => Ok(false),
            1 => Ok(true),
            _ => Err(DecodeError::OutOfRange),
        }
    };
    let zero = |cond: bool| {
        if cond {
            Ok(())
        } else {
            Err(DecodeError::OutOfRange)
        }
    };
    let i16s = |d: &[u8; 8]| [le16(d, 0) as i16, le16(d, 2) as i16, le16(d, 4) as i16];
    let message = match kind {
        Kind::LoadCommand => Message::LoadCommand(LoadCommand {
            load: [
                LoadResistance(le16(d, 0)),
                LoadResistance(le16(d, 2)),
                LoadResistance(le16(d, 4)),
            ],
            state: WireState::from_raw(high).ok_or(DecodeError::OutOfRange)?,
        }),
        Kind::PhaseVoltage => Message::PhaseVoltage(PhaseVoltage {
            raw: i16s(d),
            saturated: flag(high)?,
        }),
        Kind::PhaseCurrent => Message::PhaseCurrent(PhaseCurrent {
            raw: i16s(d),
            saturated: flag(high)?,
        }),
        Kind::HostControl => {
            zero(high == 0 && d[5] == 0 && d[4] & !0x03 == 0)?;
            Message::HostControl(HostControl {
                mode: WireMode::from_raw(d[0]).ok_or(DecodeError::OutOfRange)?,
                blend_weight: d[1],
                body_velocity_mmps: le16(d, 2) as i16,
                enable: d[4] & 1 != 0,
                fault_reset: d[4] & 2 != 0,
            })
        }
        Kind::FwStatus => {
            zero(high == 0)?;
            Message::FwStatus(FwStatus {
                state: WireState::from_raw(d[0]).ok_or(DecodeError::OutOfRange)?,
                faults: le16(d, 1),
                velocity_mmps: le16(d, 3) as i16,
                load_power_half_w: d[5],
            })
        }
        Kind::StageStatus => {
            zero(high == 0 && d[5] == 0 && d[4] & !0x01 == 0)?;
            Message::StageStatus(StageStatus {
                coil_temp_decidegc: le16(d, 0) as i16,
                dc_link_decivolt: le16(d, 2),
                hardware_short: d[4] & 1 != 0,
            })
        }
        Kind::RigSetpoint => {
            zero(high == 0)?;
            Message::RigSetpoint(RigSetpoint {
                displacement_um: le32(d, 0) as i32,
                velocity_mmps: le16(d, 4) as i16,
            })
        }
        Kind::RigFeedback => {
            zero(high == 0)?;
            Message::RigFeedback(RigFeedback {
                force_n: le16(d, 0) as i16,
                displacement_um: le32(d, 2) as i32,
            })
        }
        Kind::SimClock => {
            let mut t = [0u8; 8];
            t[..6].copy_from_slice(&d[..6]);
            Message::SimClock(SimClock {
                time_us: u64::from_le_bytes(t),
                end: flag(high)?,
            })
        }
    };
    Ok(Decoded { message, counter })
}

/// Worst-case length of a classic 8-byte data frame with bit stuffing, bits (Davis et al. 2007:
/// 55 + 10·8).
pub const WORST_CASE_FRAME_BITS: u32 = 135;

#[cfg(test)]
mod tests {

    /// The rig messages' SI conversions agree with the signal table (the DBC's factors), round
    /// to the nearest count and saturate.
    #[test]
    fn rig_messages_convert_at_the_signal_table_scale() {
        let sp = RigSetpoint::from_si(0.012_345_6, -0.987_6);
        assert_eq!((sp.displacement_um, sp.velocity_mmps), (12_346, -988));
        assert!((sp.displacement_m() - 0.012_346).abs() < 1e-9);
        assert!((sp.velocity_mps() + 0.988).abs() < 1e-6);
        let frame = encode(&Message::RigSetpoint(sp), Corner::default(), 0);
        let sigs = Kind::RigSetpoint.signals();
        let disp = sigs
            .iter()
            .find(|g| g.name == "Displacement")
            .expect("signal");
        assert_eq!(disp.raw(&frame.data), 12_346);
        assert!((disp.factor as f32 - METRE_PER_BIT).abs() < 1e-12);
        let fb = RigFeedback::from_si(-1234.4, -0.000_000_6);
        assert_eq!((fb.force_n, fb.displacement_um), (-1234, -1));
        assert_eq!(fb.force(), -1234.0);
        let fb = RigFeedback::from_si(250.0, 0.012_345_6);
        assert!((fb.displacement_m() - 0.012_346).abs() < 1e-9);
        assert_eq!(RigFeedback::from_si(1e9, 1e9).force_n, i16::MAX);
        assert_eq!(RigFeedback::from_si(0.0, 1e9).displacement_um, i32::MAX);
        assert_eq!(RigSetpoint::from_si(f32::NAN, f32::NAN).displacement_um, 0);
    }

    use super::*;

    const C0: Corner = Corner(0);

    #[test]
    fn ids_and_corners() {
        assert_eq!(CanId::new(0x800), None);
        assert_eq!(Corner::new(4), None);
        let c2 = Corner::new(2).expect("corner");
        assert_eq!(Kind::PhaseVoltage.id(c2).raw(), 0x112);
        assert_eq!(Kind::RigFeedback.id(c2).raw(), 0x301);
        assert_eq!(Kind::from_id(CanId(0x112), c2), Some(Kind::PhaseVoltage));
        assert_eq!(Kind::from_id(CanId(0x110), c2), None);
    }

    #[test]
    fn load_resistance_scaling() {
        assert_eq!(LoadResistance::from_ohm(16.667).raw(), 1667);
        assert_eq!(
            LoadResistance::from_ohm(f32::INFINITY),
            LoadResistance::OPEN
        );
        assert_eq!(LoadResistance::from_ohm(1e6), LoadResistance::MAX_FINITE);
        assert_eq!(LoadResistance::from_ohm(-1.0), LoadResistance::SHORT);
        assert_eq!(LoadResistance::from_ohm(f32::NAN), LoadResistance::SHORT);
        assert!((LoadResistance::from_raw(2100).ohm() - 21.0).abs() < 1e-4);
        assert_eq!(LoadResistance::OPEN.ohm(), f32::INFINITY);
    }

    #[test]
    fn trailer_counter_and_crc() {
        let f = encode(&Message::LoadCommand(LoadCommand::default()), C0, 0x1B);
        assert_eq!(f.data[6] & 0x0F, 0x0B);
        assert_eq!(
            f.data[7],
            crc::crc8_sae_j1850(&[0x00, 0x01, 0, 0, 0, 0, 0, 0, 0x0B])
        );
        let mut bad = f;
        bad.data[7] ^= 0x01;
        assert_eq!(decode(&bad, C0), Err(DecodeError::BadCrc));
        let mut short = f;
        short.len = 7;
        assert_eq!(decode(&short, C0), Err(DecodeError::WrongLength));
    }

    #[test]
    fn every_message_round_trips() {
        let msgs = [
            Message::LoadCommand(LoadCommand {
                load: [
                    LoadResistance(0),
                    LoadResistance(2100),
                    LoadResistance::OPEN,
                ],
                state: WireState::Active,
            }),
            Message::PhaseVoltage(PhaseVoltage {
                raw: [-32768, 0, 32767],
                saturated: true,
            }),
            Message::PhaseCurrent(PhaseCurrent {
                raw: [1, -1, 12345],
                saturated: false,
            }),
            Message::HostControl(HostControl {
                mode: WireMode::Skyhook,
                blend_weight: 200,
                body_velocity_mmps: -1234,
                enable: true,
                fault_reset: true,
            }),
            Message::FwStatus(FwStatus {
                state: WireState::Fault,
                faults: 0x8123,
                velocity_mmps: -300,
                load_power_half_w: 255,
            }),
            Message::StageStatus(StageStatus {
                coil_temp_decidegc: -400,
                dc_link_decivolt: 4800,
                hardware_short: true,
            }),
            Message::RigSetpoint(RigSetpoint {
                displacement_um: -4500,
                velocity_mmps: 424,
            }),
            Message::RigFeedback(RigFeedback {
                force_n: -1500,
                displacement_um: 4500,
            }),
            Message::SimClock(SimClock {
                time_us: SIM_TIME_MAX_US,
                end: false,
            }),
            Message::SimClock(SimClock {
                time_us: 1_180_000_000,
                end: true,
            }),
        ];
        for (i, m) in msgs.iter().enumerate() {
            let f = encode(m, C0, i as u8);
            let d = decode(&f, C0).expect("decodes");
            assert_eq!(d.message, *m);
            assert_eq!(d.counter, i as u8);
        }
    }

    /// SIM_CLOCK carries 48 bits of µs: later times saturate; its flag nibble takes 0 or 1 only.
    #[test]
    fn sim_clock_saturates_and_checks_its_flag() {
        let late = SimClock {
            time_us: u64::MAX,
            end: false,
        };
        let f = encode(&Message::SimClock(late), C0, 0);
        assert_eq!(&f.data[..6], &[0xFF; 6]);
        let d = decode(&f, C0).expect("decodes");
        assert_eq!(
            d.message,
            Message::SimClock(SimClock {
                time_us: SIM_TIME_MAX_US,
                end: false
            })
        );
        let mut f = encode(&Message::SimClock(SimClock::default()), C0, 0);
        f.data[6] = 0x20; // flag nibble 2
        f.data[7] = crc_of(f.id, &f.data[..7]);
        assert_eq!(decode(&f, C0), Err(DecodeError::OutOfRange));
    }

    #[test]
    fn out_of_range_fields_are_rejected() {
        let mut f = encode(&Message::HostControl(HostControl::default()), C0, 0);
        f.data[0] = 9; // mode 9
        f.data[7] = crc_of(f.id, &f.data[..7]);
        assert_eq!(decode(&f, C0), Err(DecodeError::OutOfRange));
        let mut f = encode(&Message::LoadCommand(LoadCommand::default()), C0, 0);
        f.data[6] = 0x70; // state 7
        f.data[7] = crc_of(f.id, &f.data[..7]);
        assert_eq!(decode(&f, C0), Err(DecodeError::OutOfRange));
    }

    /// docs/contract.md §3.3's reserved bits and bytes must be zero: each one set alone is refused.
    #[test]
    fn reserved_bits_are_refused_one_by_one() {
        let host = encode(&Message::HostControl(HostControl::default()), C0, 0);
        let stage = encode(&Message::StageStatus(StageStatus::default()), C0, 0);
        // (frame, byte, bit): HOST_CONTROL b4 bits 2–7, b5, the trailer's high nibble;
        // STAGE_STATUS b4 bits 1–7, b5, the high nibble.
        let cases = [
            (host, 4, 0x04),
            (host, 4, 0x80),
            (host, 5, 0x01),
            (host, 6, 0x10),
            (stage, 4, 0x02),
            (stage, 5, 0x01),
            (stage, 6, 0x80),
        ];
        for (frame, byte, bit) in cases {
            let mut f = frame;
            f.data[byte] |= bit;
            f.data[7] = crc_of(f.id, &f.data[..7]);
            assert_eq!(
                decode(&f, C0),
                Err(DecodeError::OutOfRange),
                "{:03X} byte {byte} bit {bit:#04x}",
                f.id.raw()
            );
        }
        // And the defined bits are accepted.
        let mut f = host;
        f.data[4] = 0x03;
        f.data[7] = crc_of(f.id, &f.data[..7]);
        assert!(decode(&f, C0).is_ok());
    }

    /// docs/contract.md §3.2's table: periods, and which side sends each kind.
    #[test]
    fn kinds_know_their_period_and_direction() {
        let period = |k: Kind| k.period_us();
        for k in [Kind::LoadCommand, Kind::PhaseVoltage, Kind::PhaseCurrent] {
            assert_eq!(period(k), 1_000, "{k:?}");
        }
        for k in [Kind::RigSetpoint, Kind::RigFeedback, Kind::SimClock] {
            assert_eq!(period(k), 1_000, "{k:?}");
        }
        assert_eq!(period(Kind::HostControl), 10_000);
        assert_eq!(period(Kind::FwStatus), 10_000);
        assert_eq!(period(Kind::StageStatus), 100_000);
        let inputs: heapless::Vec<Kind, 9> = Kind::ALL
            .into_iter()
            .filter(|k| k.firmware_input())
            .collect();
        assert_eq!(
            inputs.as_slice(),
            [
                Kind::PhaseVoltage,
                Kind::PhaseCurrent,
                Kind::HostControl,
                Kind::StageStatus,
                Kind::SimClock
            ]
        );
        let outputs: heapless::Vec<Kind, 9> = Kind::ALL
            .into_iter()
            .filter(|k| k.firmware_output())
            .collect();
        assert_eq!(outputs.as_slice(), [Kind::LoadCommand, Kind::FwStatus]);
    }

    #[test]
    fn alive_counter_counts_0_to_15_and_peeks_without_advancing() {
        let mut c = AliveCounter::default();
        for k in 0..40u8 {
            assert_eq!(c.peek(), k % 16);
            assert_eq!(c.advance(), k % 16);
        }
        assert_eq!(c.peek(), 40 % 16);
    }

    #[test]
    fn short_is_zero_and_unsafe_values_are_short() {
        assert!(LoadResistance::SHORT.is_short());
        assert!(!LoadResistance::from_ohm(5.0).is_short());
        assert!(!LoadResistance::OPEN.is_short());
        for bad in [f32::NAN, -1.0, 0.0, f32::NEG_INFINITY] {
            assert!(LoadResistance::from_ohm(bad).is_short(), "{bad}");
        }
        // 0.004 Ω rounds to the 0.01 Ω grid's 0: short as well.
        assert!(LoadResistance::from_ohm(0.004).is_short());
        assert_eq!(LoadResistance::from_ohm(0.006).raw(), 1);
    }

    #[test]
    fn any_saturated_phase_flags_the_frame() {
        for p in 0..3 {
            let mut amps = [0.5f32; 3];
            amps[p] = 1e6;
            assert!(PhaseCurrent::from_amps(amps).saturated, "current phase {p}");
            let mut volts = [1.0f32; 3];
            volts[p] = -1e6;
            assert!(
                PhaseVoltage::from_volts(volts).saturated,
                "voltage phase {p}"
            );
        }
        assert!(!PhaseCurrent::from_amps([0.5; 3]).saturated);
    }

    /// The rig's SI values round to the nearest µm and mm/s, on both sides of zero.
    #[test]
    fn rig_values_round_to_the_nearest_step() {
        let sp = RigSetpoint::from_si(-1.6e-6, -0.0026);
        assert_eq!((sp.displacement_um, sp.velocity_mmps), (-2, -3));
        let sp = RigSetpoint::from_si(-1.4e-6, -0.0024);
        assert_eq!((sp.displacement_um, sp.velocity_mmps), (-1, -2));
        let sp = RigSetpoint::from_si(1.6e-6, 0.0024);
        assert_eq!((sp.displacement_um, sp.velocity_mmps), (2, 2));
    }

    #[test]
    fn scaling_saturates_and_flags() {
        let v = PhaseVoltage::from_volts([1.0, -700.0, 12.345]);
        assert_eq!(v.raw, [50, i16::MIN, 617]);
        assert!(v.saturated);
        let i = PhaseCurrent::from_amps([0.0015, -2.0, 0.0]);
        assert_eq!(i.raw, [2, -2000, 0]);
        assert!(!i.saturated);
    }
}

/// One signal of the protocol as a DBC describes it: little-endian (Intel) bit position and
/// length, sign, and the physical scale `physical = raw · factor`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SignalSpec {
    /// Signal name (as in `rec_damper.dbc`).
    pub name: &'static str,
    /// Start bit (LSB, Intel numbering).
    pub start_bit: u8,
    /// Length, bits.
    pub len: u8,
    /// Two's-complement signed.
    pub signed: bool,
    /// Scale factor.
    pub factor: f64,
    /// Physical unit.
    pub unit: &'static str,
}

const fn sig(
    name: &'static str,
    start_bit: u8,
    len: u8,
    signed: bool,
    factor: f64,
    unit: &'static str,
) -> SignalSpec {
    SignalSpec {
        name,
        start_bit,
        len,
        signed,
        factor,
        unit,
    }
}

const COUNTER: SignalSpec = sig("AliveCounter", 48, 4, false, 1.0, "");
const CRC: SignalSpec = sig("Crc", 56, 8, false, 1.0, "");

const SIGNALS_LOAD_COMMAND: &[SignalSpec] = &[
    sig("LoadA", 0, 16, false, 0.01, "Ohm"),
    sig("LoadB", 16, 16, false, 0.01, "Ohm"),
    sig("LoadC", 32, 16, false, 0.01, "Ohm"),
    COUNTER,
    sig("FwState", 52, 4, false, 1.0, ""),
    CRC,
];

const SIGNALS_PHASE_VOLTAGE: &[SignalSpec] = &[
    sig("VoltageA", 0, 16, true, 0.02, "V"),
    sig("VoltageB", 16, 16, true, 0.02, "V"),
    sig("VoltageC", 32, 16, true, 0.02, "V"),
    COUNTER,
    sig("AdcSaturated", 52, 1, false, 1.0, ""),
    CRC,
];

const SIGNALS_PHASE_CURRENT: &[SignalSpec] = &[
    sig("CurrentA", 0, 16, true, 0.001, "A"),
    sig("CurrentB", 16, 16, true, 0.001, "A"),
    sig("CurrentC", 32, 16, true, 0.001, "A"),
    COUNTER,
    sig("AdcSaturated", 52, 1, false, 1.0, ""),
    CRC,
];

const SIGNALS_HOST_CONTROL: &[SignalSpec] = &[
    sig("Mode", 0, 8, false, 1.0, ""),
    sig("BlendWeight", 8, 8, false, 1.0 / 255.0, ""),
    sig("BodyVelocity", 16, 16, true, 0.001, "m/s"),
    sig("Enable", 32, 1, false, 1.0, ""),
    sig("FaultReset", 33, 1, false, 1.0, ""),
    COUNTER,
    CRC,
];

const SIGNALS_FW_STATUS: &[SignalSpec] = &[
    sig("State", 0, 8, false, 1.0, ""),
    sig("FaultFlags", 8, 16, false, 1.0, ""),
    sig("EstPistonVelocity", 24, 16, true, 0.001, "m/s"),
    sig("EstLoadPower", 40, 8, false, 0.5, "W"),
    COUNTER,
    CRC,
];

const SIGNALS_STAGE_STATUS: &[SignalSpec] = &[
    sig("CoilTemperature", 0, 16, true, 0.1, "degC"),
    sig("DcLinkVoltage", 16, 16, false, 0.1, "V"),
    sig("HardwareShort", 32, 1, false, 1.0, ""),
    COUNTER,
    CRC,
];

const SIGNALS_RIG_SETPOINT: &[SignalSpec] = &[
    sig("Displacement", 0, 32, true, 1e-6, "m"),
    sig("Velocity", 32, 16, true, 0.001, "m/s"),
    COUNTER,
    CRC,
];

const SIGNALS_SIM_CLOCK: &[SignalSpec] = &[
    sig("SimTime", 0, 48, false, 1e-6, "s"),
    COUNTER,
    sig("EndOfSimulation", 52, 1, false, 1.0, ""),
    CRC,
];

const SIGNALS_RIG_FEEDBACK: &[SignalSpec] = &[
    sig("Force", 0, 16, true, 1.0, "N"),
    sig("Displacement", 16, 32, true, 1e-6, "m"),
    COUNTER,
    CRC,
];

impl Kind {
    /// The signals of this frame, E2E trailer included (what `rec_damper.dbc` must say).
    pub const fn signals(self) -> &'static [SignalSpec] {
        match self {
            Kind::LoadCommand => SIGNALS_LOAD_COMMAND,
            Kind::PhaseVoltage => SIGNALS_PHASE_VOLTAGE,
            Kind::PhaseCurrent => SIGNALS_PHASE_CURRENT,
            Kind::HostControl => SIGNALS_HOST_CONTROL,
            Kind::FwStatus => SIGNALS_FW_STATUS,
            Kind::StageStatus => SIGNALS_STAGE_STATUS,
            Kind::RigSetpoint => SIGNALS_RIG_SETPOINT,
            Kind::RigFeedback => SIGNALS_RIG_FEEDBACK,
            Kind::SimClock => SIGNALS_SIM_CLOCK,
        }
    }
}

impl SignalSpec {
    /// The raw value of this signal in `data` (sign-extended when signed).
    pub fn raw(&self, data: &[u8; 8]) -> i64 {
        let word = u64::from_le_bytes(*data);
        let len = u32::from(self.len);
        let mask = if len >= 64 {
            u64::MAX
        } else {
            (1u64 << len) - 1
        };
        let v = (word >> self.start_bit) & mask;
        if self.signed && len < 64 && v & (1 << (len - 1)) != 0 {
            (v | !mask) as i64
        } else {
            v as i64
        }
    }
}
