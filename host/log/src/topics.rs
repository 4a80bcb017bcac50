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
}

#[cfg(test)]
mod tests {
    use super::*;
    use firmware::Frame;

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
