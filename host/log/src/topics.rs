//! The log's one table of topics and schemas ([`TOPICS`]), and the `ros1` serialisation of
//! the records ([`ros1`]): what the writer declares, what the readers look for, and what a
//! viewer decodes.

/// A message schema of the log.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Schema {
    /// Its name (`recd/CanFrame`).
    pub name: &'static str,
    /// `ros1msg` (Foxglove decodes it), or `jsonschema`.
    pub encoding: &'static str,
    /// The definition.
    pub data: &'static str,
}

/// One topic of the log.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Topic {
    /// The topic (`/plant`).
    pub name: &'static str,
    /// `ros1` or `json`.
    pub message_encoding: &'static str,
    /// Its messages' schema.
    pub schema: Schema,
    /// In chunks of its own, which a reader that does not need it skips undecoded (see
    /// [`crate::mcap_stream::McapStream::add_bulk_channel`]).
    pub bulk: bool,
    /// Its channel is declared with its first message (a log may have no summary), not when the
    /// file is opened.
    pub on_demand: bool,
}

/// The schemas: `ros1msg` (plant signals are `float32`, see [`ros1`]), and JSON for the run's
/// documents.
pub mod schema {
    use super::Schema;

    /// A CAN frame as it was on the bus.
    pub const CAN_FRAME: Schema = Schema {
        name: "recd/CanFrame",
        encoding: "ros1msg",
        data: "uint16 id\nuint8 dlc\nuint8[8] data\n",
    };
    /// The plant at the end of a tick.
    pub const PLANT_STATE: Schema = Schema {
        name: "recd/PlantState",
        encoding: "ros1msg",
        data: "float32 road_m\nfloat32 sprung_position_m\nfloat32 sprung_velocity_mps\nfloat32 unsprung_position_m\nfloat32 unsprung_velocity_mps\nfloat32 piston_position_m\nfloat32 piston_velocity_mps\nfloat32 body_accel_mps2\nfloat32 damper_force_n\nfloat32 road_holding\nfloat32[3] load_ohm\nfloat32[3] emf_v\nfloat32[3] terminal_voltage_v\nfloat32[3] current_a\nfloat32 load_power_w\nfloat32 coil_loss_w\nfloat32 iron_loss_w\nfloat32 damper_power_w\n",
    };
    /// A decoded FW_STATUS.
    pub const FW_STATUS: Schema = Schema {
        name: "recd/FwStatus",
        encoding: "ros1msg",
        data: "uint8 state\nuint16 faults\nfloat64 velocity_mps\nfloat64 load_power_w\n",
    };
    /// A change of the firmware state (states: 0 boot, 1 standby, 2 active, 3 fault).
    pub const STATE_CHANGE: Schema = Schema {
        name: "recd/StateChange",
        encoding: "ros1msg",
        data: "uint8 from\nuint8 to\nuint16 faults\n",
    };
    /// A classical or CAN FD frame with an 11- or 29-bit identifier as a vehicle logger saw it,
    /// on its logger channel (a vehicle log converted to MCAP, [`super::BUS`]).
    pub const BUS_FRAME: Schema = Schema {
        name: "recd/BusFrame",
        encoding: "ros1msg",
        data: "uint32 id\nbool extended\nbool fd\nuint16 channel\nuint8[] data\n",
    };
    /// A JSON document (an object).
    pub const JSON: Schema = Schema {
        name: "recd/Json",
        encoding: "jsonschema",
        data: r#"{"type":"object"}"#,
    };
}

const fn ros1_topic(name: &'static str, schema: Schema, bulk: bool) -> Topic {
    Topic {
        name,
        message_encoding: "ros1",
        schema,
        bulk,
        on_demand: false,
    }
}

const fn json_topic(name: &'static str) -> Topic {
    Topic {
        name,
        message_encoding: "json",
        schema: schema::JSON,
        bulk: false,
        on_demand: true,
    }
}

/// Frames the firmware received (from the stage and the host node; SIM_CLOCK in lockstep).
pub const HOST_TO_FIRMWARE: Topic = ros1_topic("/can/host_to_firmware", schema::CAN_FRAME, false);
/// Frames the firmware sent.
pub const FIRMWARE_TO_HOST: Topic = ros1_topic("/can/firmware_to_host", schema::CAN_FRAME, false);
/// The plant state, every tick (two thirds of a run log).
pub const PLANT: Topic = ros1_topic("/plant", schema::PLANT_STATE, true);
/// FW_STATUS, decoded.
pub const FW_STATUS: Topic = ros1_topic("/firmware/status", schema::FW_STATUS, false);
/// Each change of the firmware state carried by LOAD_COMMAND.
pub const FW_STATE: Topic = ros1_topic("/firmware/state", schema::STATE_CHANGE, false);
/// The run's parameters (see [`crate::LogSink::run_params`]), before the first frame.
pub const RUN_PARAMS: Topic = json_topic("/run/params");
/// The run's summary (the command's JSON report), the last message.
pub const RUN_SUMMARY: Topic = json_topic("/run/summary");

/// The frames of a vehicle log converted to MCAP by `recd convert` (not a run log's topic: a
/// run's frames are the two directions above, in [`schema::CAN_FRAME`]).
pub const BUS: Topic = ros1_topic("/can/bus", schema::BUS_FRAME, false);

/// Every topic of a `recd` log, in the order their channels are declared (the schemas in the
/// order of their first topic). Other JSON topics may occur; they share [`schema::JSON`].
pub const TOPICS: [Topic; 7] = [
    HOST_TO_FIRMWARE,
    FIRMWARE_TO_HOST,
    PLANT,
    FW_STATUS,
    FW_STATE,
    RUN_PARAMS,
    RUN_SUMMARY,
];

/// ros1 serialisation of the records (little-endian, fixed arrays without length).
pub mod ros1 {
    use crate::PlantRecord;
    use firmware::protocol::FwStatus;
    use firmware::Frame;

    /// `recd/CanFrame`.
    pub fn can_frame(out: &mut Vec<u8>, f: &Frame) {
        out.extend_from_slice(&f.id.raw().to_le_bytes());
        out.push(f.len);
        out.extend_from_slice(&f.data);
    }

    /// Parses `recd/CanFrame`: `None` for anything but 11 bytes, an 11-bit identifier and a DLC
    /// of 0–8 (a classical frame; a DLC above 8 is refused, not cut to 8).
    pub fn parse_can_frame(data: &[u8]) -> Option<Frame> {
        let &[lo, hi, len, ref payload @ ..] = data else {
            return None;
        };
        if payload.len() != 8 {
            return None;
        }
        let id = firmware::CanId::new(u16::from_le_bytes([lo, hi]))?;
        Frame::new(id, payload.get(..usize::from(len))?)
    }

    /// `recd/BusFrame` (ros1: `uint8[]` is a `uint32` length and the bytes).
    pub fn bus_frame(out: &mut Vec<u8>, f: &recd_vehicle::BusFrame) {
        out.extend_from_slice(&f.id.to_le_bytes());
        out.push(u8::from(f.extended));
        out.push(u8::from(f.fd));
        out.extend_from_slice(&f.channel.to_le_bytes());
        out.extend_from_slice(&u32::from(f.len).to_le_bytes());
        out.extend_from_slice(f.payload());
    }

    /// Parses `recd/BusFrame` logged at `time_ns`: `None` unless it is one frame a bus can carry
    /// (an identifier in its range, a classical length of 0–8 or a CAN FD length, nothing after
    /// the data).
    pub fn parse_bus_frame(time_ns: u64, data: &[u8]) -> Option<recd_vehicle::BusFrame> {
        let (head, payload) = data.split_at_checked(12)?;
        let id = u32::from_le_bytes(head[..4].try_into().ok()?);
        let flag = |b: u8| match b {
            0 => Some(false),
            1 => Some(true),
            _ => None,
        };
        let (extended, fd) = (flag(head[4])?, flag(head[5])?);
        let channel = u16::from_le_bytes([head[6], head[7]]);
        let len = u32::from_le_bytes(head[8..12].try_into().ok()?) as usize;
        let max_id = if extended { 0x1FFF_FFFF } else { 0x7FF };
        let fits = if fd {
            recd_vehicle::is_fd_length(len) && len <= 64
        } else {
            len <= 8
        };
        if id > max_id || !fits || payload.len() != len {
            return None;
        }
        let mut f = recd_vehicle::BusFrame::new(time_ns, id, extended, payload);
        f.fd = fd;
        f.channel = channel;
        Some(f)
    }

    /// `recd/PlantState` as read back: every signal as logged, `float32` (see [`plant`]).
    #[derive(Debug, Clone, Copy, Default, PartialEq)]
    pub struct PlantState {
        /// Road elevation under the tyre, m.
        pub road_m: f32,
        /// Body displacement from static equilibrium, m.
        pub sprung_position_m: f32,
        /// Body velocity, m/s.
        pub sprung_velocity_mps: f32,
        /// Wheel displacement from static equilibrium, m.
        pub unsprung_position_m: f32,
        /// Wheel velocity, m/s.
        pub unsprung_velocity_mps: f32,
        /// Piston (relative) displacement `z_s − z_us`, m.
        pub piston_position_m: f32,
        /// Piston velocity `ż_s − ż_us`, m/s, positive in extension.
        pub piston_velocity_mps: f32,
        /// Body acceleration, m/s².
        pub body_accel_mps2: f32,
        /// Damper force opposing the piston velocity, N.
        pub damper_force_n: f32,
        /// Road-holding index η (paper eq. 11).
        pub road_holding: f32,
        /// Load resistance `R_L` of each phase during the tick, Ω.
        pub load_ohm: [f32; 3],
        /// Back-EMF per phase, V.
        pub emf_v: [f32; 3],
        /// Terminal voltage across the load per phase, V.
        pub terminal_voltage_v: [f32; 3],
        /// Phase current, A.
        pub current_a: [f32; 3],
        /// Power into the load resistors (harvested), W.
        pub load_power_w: f32,
        /// Power lost in the coil resistance, W.
        pub coil_loss_w: f32,
        /// Power lost in the back iron, W.
        pub iron_loss_w: f32,
        /// Mechanical power absorbed by the damper `F·v`, W.
        pub damper_power_w: f32,
    }

    /// Bytes of a `recd/PlantState` message: 26 `float32`.
    pub const PLANT_STATE_BYTES: usize = 26 * 4;

    /// Parses `recd/PlantState`: `None` for anything but [`PLANT_STATE_BYTES`] bytes.
    pub fn parse_plant(data: &[u8]) -> Option<PlantState> {
        if data.len() != PLANT_STATE_BYTES {
            return None;
        }
        let mut x = [0f32; 26];
        for (v, b) in x.iter_mut().zip(data.chunks_exact(4)) {
            *v = f32::from_le_bytes([b[0], b[1], b[2], b[3]]);
        }
        let three = |k: usize| [x[k], x[k + 1], x[k + 2]];
        Some(PlantState {
            road_m: x[0],
            sprung_position_m: x[1],
            sprung_velocity_mps: x[2],
            unsprung_position_m: x[3],
            unsprung_velocity_mps: x[4],
            piston_position_m: x[5],
            piston_velocity_mps: x[6],
            body_accel_mps2: x[7],
            damper_force_n: x[8],
            road_holding: x[9],
            load_ohm: three(10),
            emf_v: three(13),
            terminal_voltage_v: three(16),
            current_a: three(19),
            load_power_w: x[22],
            coil_loss_w: x[23],
            iron_loss_w: x[24],
            damper_power_w: x[25],
        })
    }

    impl PlantState {
        /// The message's 26 values in their wire order, which is [`PLANT_CHANNELS`]' order
        /// (the inverse of [`parse_plant`]).
        pub fn values(&self) -> [f32; 26] {
            let mut v = [0f32; 26];
            v[..10].copy_from_slice(&[
                self.road_m,
                self.sprung_position_m,
                self.sprung_velocity_mps,
                self.unsprung_position_m,
                self.unsprung_velocity_mps,
                self.piston_position_m,
                self.piston_velocity_mps,
                self.body_accel_mps2,
                self.damper_force_n,
                self.road_holding,
            ]);
            let threes = [
                self.load_ohm,
                self.emf_v,
                self.terminal_voltage_v,
                self.current_a,
            ];
            for (k, three) in threes.iter().enumerate() {
                v[10 + 3 * k..13 + 3 * k].copy_from_slice(three);
            }
            v[22..].copy_from_slice(&[
                self.load_power_w,
                self.coil_loss_w,
                self.iron_loss_w,
                self.damper_power_w,
            ]);
            v
        }
    }

    fn f64s(out: &mut Vec<u8>, xs: &[f64]) {
        for x in xs {
            out.extend_from_slice(&x.to_le_bytes());
        }
    }

    /// Plant signals go out as `float32`: seven significant digits are far below any sensor's
    /// resolution on the bench, and they halve the log (the run itself is reproducible exactly
    /// from its logged parameters and seed).
    fn f32s(out: &mut Vec<u8>, xs: &[f64]) {
        for x in xs {
            out.extend_from_slice(&(*x as f32).to_le_bytes());
        }
    }

    /// The `recd/PlantState` fields in the order [`plant`] writes them, as channels: name and
    /// unit (the names of the MF4 plant group; the three-phase fields one channel per phase).
    pub const PLANT_CHANNELS: [(&str, &str); 26] = [
        ("road_m", "m"),
        ("sprung_position_m", "m"),
        ("sprung_velocity_mps", "m/s"),
        ("unsprung_position_m", "m"),
        ("unsprung_velocity_mps", "m/s"),
        ("piston_position_m", "m"),
        ("piston_velocity_mps", "m/s"),
        ("body_accel_mps2", "m/s^2"),
        ("damper_force_n", "N"),
        ("road_holding", ""),
        ("load_a_ohm", "Ohm"),
        ("load_b_ohm", "Ohm"),
        ("load_c_ohm", "Ohm"),
        ("emf_a_v", "V"),
        ("emf_b_v", "V"),
        ("emf_c_v", "V"),
        ("terminal_voltage_a_v", "V"),
        ("terminal_voltage_b_v", "V"),
        ("terminal_voltage_c_v", "V"),
        ("current_a_a", "A"),
        ("current_b_a", "A"),
        ("current_c_a", "A"),
        ("load_power_w", "W"),
        ("coil_loss_w", "W"),
        ("iron_loss_w", "W"),
        ("damper_power_w", "W"),
    ];

    /// `recd/PlantState`.
    pub fn plant(out: &mut Vec<u8>, p: &PlantRecord) {
        let s = &p.sample;
        f32s(
            out,
            &[
                s.road_m,
                s.state.sprung_position_m,
                s.state.sprung_velocity_mps,
                s.state.unsprung_position_m,
                s.state.unsprung_velocity_mps,
                s.piston_position_m,
                s.piston_velocity_mps,
                s.body_accel_mps2,
                s.damper_force_n,
                s.road_holding,
            ],
        );
        f32s(out, &p.load_ohm);
        f32s(out, &s.emf_v);
        f32s(out, &s.terminal_voltage_v);
        f32s(out, &s.current_a);
        f32s(
            out,
            &[
                s.load_power_w,
                s.coil_loss_w,
                s.iron_loss_w,
                s.damper_power_w,
            ],
        );
    }

    /// `recd/FwStatus`.
    pub fn status(out: &mut Vec<u8>, s: &FwStatus) {
        out.push(s.state as u8);
        out.extend_from_slice(&s.faults.to_le_bytes());
        f64s(
            out,
            &[
                f64::from(s.velocity_mmps) * 1e-3,
                f64::from(s.load_power_half_w) * 0.5,
            ],
        );
    }

    /// `recd/StateChange`: the state left, the state entered, the fault flags (LE).
    pub fn state_change(out: &mut Vec<u8>, from: u8, to: u8, faults: u16) {
        out.extend_from_slice(&[from, to]);
        out.extend_from_slice(&faults.to_le_bytes());
    }
}

/// The filter in front of `/firmware/state`: a state change is kept only when it enters a
/// state other than the last one kept, so that a change recorded twice (the host's view of the
/// stage and the firmware's own trace can both report it) is one message. The log and the live
/// view apply this same filter, so a viewer sees the log's messages.
#[derive(Debug, Clone, Copy, Default)]
pub struct StateChanges {
    last: Option<u8>,
}

impl StateChanges {
    /// Whether a change into `to` is a change (and, if so, remembers it).
    pub fn admit(&mut self, to: u8) -> bool {
        if self.last == Some(to) {
            return false;
        }
        self.last = Some(to);
        true
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use firmware::Frame;

    /// A plant record reads back as it was written, to `float32`; other sizes are refused.
    #[test]
    fn a_plant_state_reads_back() {
        let mut sample = models::PlantSample {
            road_m: 0.01,
            piston_velocity_mps: -0.3,
            damper_power_w: 12.5,
            ..models::PlantSample::default()
        };
        sample.state.sprung_velocity_mps = 0.2;
        sample.current_a = [1.0, -2.0, 3.0];
        let record = crate::PlantRecord {
            sample,
            load_ohm: [4.7, 5.0, 6.25],
        };
        let mut buf = Vec::new();
        ros1::plant(&mut buf, &record);
        assert_eq!(buf.len(), ros1::PLANT_STATE_BYTES);
        let state = ros1::parse_plant(&buf).expect("parses");
        assert_eq!(state.road_m, 0.01f32);
        assert_eq!(state.sprung_velocity_mps, 0.2f32);
        assert_eq!(state.piston_velocity_mps, -0.3f32);
        assert_eq!(state.load_ohm, [4.7f32, 5.0, 6.25]);
        assert_eq!(state.current_a, [1.0f32, -2.0, 3.0]);
        assert_eq!(state.damper_power_w, 12.5f32);
        assert_eq!(state.iron_loss_w, 0.0);
        // values() is the wire order: the message's floats, one for one.
        let wire: Vec<f32> = buf
            .chunks_exact(4)
            .map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]]))
            .collect();
        assert_eq!(state.values().to_vec(), wire);
        assert_eq!(
            state.values()[6],
            -0.3f32,
            "piston_velocity_mps is PLANT_CHANNELS[6]"
        );
        assert_eq!(ros1::PLANT_CHANNELS[6].0, "piston_velocity_mps");
        assert_eq!(ros1::parse_plant(&buf[1..]), None);
        buf.push(0);
        assert_eq!(ros1::parse_plant(&buf), None);
    }

    /// A logged frame is 11 bytes with a DLC of 0–8: a DLC above 8 (a hostile or CAN FD length
    /// code) is refused, not cut to 8; so are other sizes and identifiers above 11 bits.
    #[test]
    fn only_classical_frames_parse() {
        let f = Frame::new(firmware::CanId::new(0x110).expect("id"), &[1, 2, 3]).expect("frame");
        let mut buf = Vec::new();
        ros1::can_frame(&mut buf, &f);
        assert_eq!(ros1::parse_can_frame(&buf), Some(f));
        for dlc in [9u8, 15, 255] {
            let mut bad = buf.clone();
            bad[2] = dlc;
            assert_eq!(ros1::parse_can_frame(&bad), None, "DLC {dlc}");
        }
        let mut wide = buf.clone();
        wide[..2].copy_from_slice(&0x800u16.to_le_bytes());
        assert_eq!(ros1::parse_can_frame(&wide), None);
        assert_eq!(ros1::parse_can_frame(&buf[..10]), None);
        assert_eq!(ros1::parse_can_frame(&[]), None);
    }
}
