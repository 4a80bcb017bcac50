//! One signal of a DBC, decoded from frames: `MESSAGE.SIGNAL` looked up in the DBC (parsed by
//! `can-dbc`), its bits read as the DBC says (Intel or Motorola byte order, signed or
//! unsigned, IEEE float where `SIG_VALTYPE_` says so), scaled by its factor and offset, and its
//! unit kept. A multiplexed signal is decoded only from frames whose multiplexor has the
//! signal's value; extended multiplexing (`SG_MUL_VAL_`) is refused by name.

use crate::{BusFrame, LogError};
use can_dbc::{ByteOrder, MessageId, MultiplexIndicator, SignalExtendedValueType, ValueType};
use std::path::Path;

/// The largest DBC read, bytes (a whole vehicle's DBC is a few MiB).
pub const MAX_DBC_BYTES: u64 = 32 << 20;

/// Where a signal's bits are and what they mean.
#[derive(Debug, Clone, PartialEq)]
pub struct Bits {
    /// The DBC's start bit.
    pub start_bit: u16,
    /// Length, bits (1–64).
    pub size: u16,
    /// Intel (little-endian) rather than Motorola.
    pub little_endian: bool,
    /// Two's complement.
    pub signed: bool,
    /// IEEE 754 (size 32 or 64).
    pub float: bool,
}

impl Bits {
    /// The raw value in `data`, or `None` where the frame is too short for it.
    pub fn raw(&self, data: &[u8]) -> Option<f64> {
        let size = u32::from(self.size);
        let mut v: u64 = 0;
        if self.little_endian {
            for i in 0..size {
                let pos = u32::from(self.start_bit) + i;
                v |= u64::from(bit(data, pos)?) << i;
            }
        } else {
            // Motorola: the start bit is the most significant; bits run down within a byte
            // and on to bit 7 of the next byte (the DBC's sawtooth numbering).
            let mut pos = u32::from(self.start_bit);
            for _ in 0..size {
                v = v << 1 | u64::from(bit(data, pos)?);
                pos = if pos % 8 == 0 { pos + 15 } else { pos - 1 };
            }
        }
        Some(if self.float {
            if size == 32 {
                f64::from(f32::from_bits(v as u32))
            } else {
                f64::from_bits(v)
            }
        } else if self.signed && size < 64 && v >> (size - 1) & 1 == 1 {
            (v | !0u64 << size) as i64 as f64
        } else if self.signed {
            v as i64 as f64
        } else {
            v as f64
        })
    }
}

/// Bit `pos` (byte `pos / 8`, bit `pos % 8` from the least significant) of `data`.
fn bit(data: &[u8], pos: u32) -> Option<u8> {
    let byte = data.get(usize::try_from(pos / 8).ok()?)?;
    Some(byte >> (pos % 8) & 1)
}

/// One signal of one message, ready to decode.
#[derive(Debug, Clone, PartialEq)]
pub struct SignalDecoder {
    /// `MESSAGE.SIGNAL` as asked for.
    pub name: String,
    /// The message's identifier.
    pub id: u32,
    /// A 29-bit identifier.
    pub extended: bool,
    /// The signal's bits.
    pub bits: Bits,
    /// Physical = raw × factor + offset.
    pub factor: f64,
    /// Physical = raw × factor + offset.
    pub offset: f64,
    /// The DBC's unit (may be empty).
    pub unit: String,
    /// The multiplexor's bits and the value that selects this signal.
    pub multiplexor: Option<(Bits, u64)>,
}

fn bits_of(s: &can_dbc::Signal, float: bool) -> Result<Bits, String> {
    let size = s.signal_size;
    if !(1..=64).contains(&size) || (float && size != 32 && size != 64) || s.start_bit > 511 {
        return Err(format!(
            "signal `{}`: start bit {} and length {size} bits cannot be decoded",
            s.name(),
            s.start_bit
        ));
    }
    Ok(Bits {
        start_bit: s.start_bit as u16,
        size: size as u16,
        little_endian: *s.byte_order() == ByteOrder::LittleEndian,
        signed: *s.value_type() == ValueType::Signed,
        float,
    })
}

/// The DBC text of `path` parsed (bounded in size; not UTF-8 or not a DBC is an error).
pub fn parse(path: &Path) -> Result<can_dbc::DBC, LogError> {
    let bad = |what: String| LogError::Dbc {
        path: path.to_path_buf(),
        what,
    };
    let file = std::fs::File::open(path).map_err(|source| LogError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    let mut bytes = Vec::new();
    std::io::Read::read_to_end(
        &mut std::io::Read::take(file, MAX_DBC_BYTES + 1),
        &mut bytes,
    )
    .map_err(|source| LogError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    if bytes.len() as u64 > MAX_DBC_BYTES {
        return Err(bad(format!("larger than {} MiB", MAX_DBC_BYTES >> 20)));
    }
    // Vector's editor writes Windows-1252; the structure is ASCII, so other bytes (in comments
    // and names of values) are replaced rather than refused.
    let text = String::from_utf8_lossy(&bytes);
    // Where the parser stopped: the line and the text there.
    let at = |rest: &str| {
        let line = text[..text.len() - rest.len()].lines().count().max(1);
        let near: String = rest.chars().take(40).collect();
        format!("line {line}, near `{}`", near.escape_debug())
    };
    match can_dbc::DBC::try_from(text.as_ref()) {
        Ok(dbc) => Ok(dbc),
        Err(can_dbc::Error::Incomplete(_, rest)) => {
            Err(bad(format!("does not parse as a DBC at {}", at(rest))))
        }
        Err(can_dbc::Error::Nom(nom::Err::Error(e) | nom::Err::Failure(e))) => {
            Err(bad(format!("does not parse as a DBC at {}", at(e.input))))
        }
        Err(e) => Err(bad(format!("does not parse as a DBC: {e:?}"))),
    }
}

/// The message and signal that `name` (`MESSAGE.SIGNAL`) names in `dbc`; what is missing names
/// what there is.
fn find<'a>(
    dbc: &'a can_dbc::DBC,
    name: &str,
) -> Result<(&'a can_dbc::Message, &'a can_dbc::Signal), String> {
    let (msg_name, sig_name) = name
        .split_once('.')
        .ok_or_else(|| format!("`{name}` is not `MESSAGE.SIGNAL`"))?;
    let msg = dbc
        .messages()
        .iter()
        .find(|m| m.message_name() == msg_name)
        .ok_or_else(|| {
            let mut known: Vec<&str> = dbc
                .messages()
                .iter()
                .map(|m| m.message_name().as_str())
                .collect();
            known.truncate(20);
            format!("no message `{msg_name}` (messages: {})", known.join(", "))
        })?;
    let sig = msg
        .signals()
        .iter()
        .find(|s| s.name() == sig_name)
        .ok_or_else(|| {
            let known: Vec<&str> = msg.signals().iter().map(|s| s.name().as_str()).collect();
            format!(
                "message `{msg_name}` has no signal `{sig_name}` (signals: {})",
                known.join(", ")
            )
        })?;
    Ok((msg, sig))
}

/// The multiplexor's bits and the value that selects `sig`, if `sig` is multiplexed.
fn multiplexor(
    msg: &can_dbc::Message,
    sig: &can_dbc::Signal,
) -> Result<Option<(Bits, u64)>, String> {
    let (MultiplexIndicator::MultiplexedSignal(v)
    | MultiplexIndicator::MultiplexorAndMultiplexedSignal(v)) = *sig.multiplexer_indicator()
    else {
        return Ok(None);
    };
    let m = msg
        .signals()
        .iter()
        .find(|s| {
            matches!(
                s.multiplexer_indicator(),
                MultiplexIndicator::Multiplexor
                    | MultiplexIndicator::MultiplexorAndMultiplexedSignal(_)
            ) && s.name() != sig.name()
        })
        .ok_or_else(|| {
            format!(
                "`{}` is multiplexed but `{}` has no multiplexor",
                sig.name(),
                msg.message_name()
            )
        })?;
    Ok(Some((bits_of(m, false)?, v)))
}

impl SignalDecoder {
    /// The decoder of `name` (`MESSAGE.SIGNAL`) in `dbc`, read from `path` (named in errors).
    pub fn new(dbc: &can_dbc::DBC, path: &Path, name: &str) -> Result<Self, LogError> {
        let bad = |what: String| LogError::Dbc {
            path: path.to_path_buf(),
            what,
        };
        let (msg, sig) = find(dbc, name).map_err(bad)?;
        let id = *msg.message_id();
        if dbc
            .extended_multiplex()
            .iter()
            .any(|x| *x.message_id() == id)
        {
            return Err(bad(format!(
                "message `{}` uses extended multiplexing (SG_MUL_VAL_), which recd does not decode",
                msg.message_name()
            )));
        }
        let float = matches!(
            dbc.extended_value_type_for_signal(id, sig.name()),
            Some(
                SignalExtendedValueType::IEEEfloat32Bit | SignalExtendedValueType::IEEEdouble64bit
            )
        );
        let (raw_id, extended) = match id {
            MessageId::Standard(v) => (u32::from(v), false),
            MessageId::Extended(v) => (v & 0x1FFF_FFFF, true),
        };
        if !sig.factor.is_finite() || !sig.offset.is_finite() {
            return Err(bad(format!(
                "`{name}` has a factor or offset that is not finite"
            )));
        }
        Ok(Self {
            name: name.to_string(),
            id: raw_id,
            extended,
            bits: bits_of(sig, float).map_err(bad)?,
            factor: sig.factor,
            offset: sig.offset,
            unit: sig.unit().clone(),
            multiplexor: multiplexor(msg, sig).map_err(bad)?,
        })
    }

    /// The physical value in `frame`: `None` for another message, a frame too short, or another
    /// multiplexor value.
    pub fn decode(&self, frame: &BusFrame) -> Option<f64> {
        if frame.id != self.id || frame.extended != self.extended {
            return None;
        }
        let data = frame.payload();
        if let Some((bits, value)) = &self.multiplexor {
            if bits.raw(data)? != *value as f64 {
                return None;
            }
        }
        Some(self.bits.raw(data)? * self.factor + self.offset)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn bits(start_bit: u16, size: u16, little_endian: bool, signed: bool) -> Bits {
        Bits {
            start_bit,
            size,
            little_endian,
            signed,
            float: false,
        }
    }

    #[test]
    fn intel_and_motorola_as_the_dbc_numbers_them() {
        // Intel, 16 bits from bit 8: bytes 1 (low) and 2 (high).
        let d = [0x00, 0x34, 0x12, 0x00];
        assert_eq!(bits(8, 16, true, false).raw(&d), Some(f64::from(0x1234)));
        // Motorola, start bit 15 (the MSB of byte 1), 16 bits: bytes 1 (high) and 2 (low).
        assert_eq!(bits(15, 16, false, false).raw(&d), Some(f64::from(0x3412)));
        // Motorola 12 bits from bit 7: byte 0's 8 bits then the top nibble of byte 1.
        let d = [0xAB, 0xC0];
        assert_eq!(bits(7, 12, false, false).raw(&d), Some(f64::from(0xABC)));
        // Signed: 0xFF in 8 bits is −1; 0x80 in 8 bits is −128.
        assert_eq!(bits(0, 8, true, true).raw(&[0xFF]), Some(-1.0));
        assert_eq!(bits(0, 8, true, true).raw(&[0x80]), Some(-128.0));
        assert_eq!(bits(0, 64, true, true).raw(&[0xFF; 8]), Some(-1.0));
        // A frame too short for the signal.
        assert_eq!(bits(8, 16, true, false).raw(&[0; 2]), None);
    }
}
