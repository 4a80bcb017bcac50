//! The host node: the one producer of HOST_CONTROL (docs/contract.md §3.3), for every run that
//! commands a firmware (the closed loop on loopback or SocketCAN, and the bench).
//!
//! HOST_CONTROL carries the controller the firmware runs (mode and, for `blend:W`, the weight
//! `W` on 0–255), the vehicle body's vertical velocity (the skyhook controller's one input, in
//! mm/s), enable, and a fault-reset request. The node keeps the frame's alive counter, so a
//! caller only says what the vehicle is doing. Where there is no vehicle body (a bench profile
//! that moves the piston on a set path: sine, sweep, the drive cycles' piston motion) the body
//! velocity is 0, as for a damper held in a fixed frame, and skyhook then asks for no force.

use crate::error::HostError;
use firmware::protocol::{encode, AliveCounter, Frame, HostControl, Message, WireMode};
use firmware::Corner;

/// The controller the host asks the firmware for (`--controller`, parsed by clap through
/// [`FromStr`](core::str::FromStr)).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Controller {
    /// Track the hydraulic reference curve.
    Comfort,
    /// `R_L = R_i`.
    Harvest,
    /// Blend with weight 0–1.
    Blend(f64),
    /// Skyhook.
    Skyhook,
}

impl core::str::FromStr for Controller {
    type Err = String;

    /// Parses `comfort|harvest|blend:W|skyhook`; the error says what is wrong with the text.
    fn from_str(text: &str) -> Result<Self, String> {
        match text {
            "comfort" => Ok(Self::Comfort),
            "harvest" => Ok(Self::Harvest),
            "skyhook" => Ok(Self::Skyhook),
            _ => {
                let w = text.strip_prefix("blend:").ok_or_else(|| {
                    format!("`{text}`: expected comfort, harvest, blend:W (0 ≤ W ≤ 1) or skyhook")
                })?;
                let w: f64 = w
                    .parse()
                    .map_err(|_| format!("`{w}` in `{text}` is not a number"))?;
                if !(0.0..=1.0).contains(&w) {
                    return Err(format!("blend weight {w} must be between 0 and 1"));
                }
                Ok(Self::Blend(w))
            }
        }
    }
}

impl core::fmt::Display for Controller {
    /// The name as given on the command line.
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(&self.name())
    }
}

impl Controller {
    /// Parses `comfort|harvest|blend:W|skyhook` (the error names `--controller`).
    pub fn parse(text: &str) -> Result<Self, HostError> {
        text.parse().map_err(|why| HostError::BadValue {
            option: "--controller",
            why,
        })
    }

    /// The name as given on the command line.
    pub fn name(&self) -> String {
        match self {
            Self::Comfort => "comfort".into(),
            Self::Harvest => "harvest".into(),
            Self::Blend(w) => format!("blend:{w}"),
            Self::Skyhook => "skyhook".into(),
        }
    }

    /// The mode and blend weight on the wire (the weight W·255 rounded, 0 outside blend).
    pub fn wire(&self) -> (WireMode, u8) {
        match self {
            Self::Comfort => (WireMode::Comfort, 0),
            Self::Harvest => (WireMode::Harvest, 0),
            Self::Blend(w) => (WireMode::Blend, (w.clamp(0.0, 1.0) * 255.0).round() as u8),
            Self::Skyhook => (WireMode::Skyhook, 0),
        }
    }
}

/// HOST_CONTROL for `controller` with the body moving at `body_velocity_mps` (saturated to the
/// signal's ±32.767 m/s), enabled.
pub fn host_control(controller: Controller, body_velocity_mps: f64, fault_reset: bool) -> Message {
    let (mode, blend_weight) = controller.wire();
    let body_velocity_mmps = if body_velocity_mps.is_finite() {
        (body_velocity_mps * 1000.0)
            .round()
            .clamp(-32768.0, 32767.0) as i16
    } else {
        0
    };
    Message::HostControl(HostControl {
        mode,
        blend_weight,
        body_velocity_mmps,
        enable: true,
        fault_reset,
    })
}

/// The host's side of one corner: sends HOST_CONTROL with its own alive counter.
#[derive(Debug, Clone)]
pub struct HostNode {
    corner: Corner,
    controller: Controller,
    counter: AliveCounter,
}

impl HostNode {
    /// A node asking `corner`'s firmware for `controller`; its first frame has counter 0.
    pub fn new(corner: Corner, controller: Controller) -> Self {
        Self {
            corner,
            controller,
            counter: AliveCounter::default(),
        }
    }

    /// The controller asked for.
    pub fn controller(&self) -> Controller {
        self.controller
    }

    /// The next HOST_CONTROL frame (advances the alive counter).
    pub fn frame(&mut self, body_velocity_mps: f64, fault_reset: bool) -> Frame {
        let msg = host_control(self.controller, body_velocity_mps, fault_reset);
        encode(&msg, self.corner, self.counter.advance())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use firmware::protocol::{decode, Decoded};

    fn decoded(f: &Frame) -> (HostControl, u8) {
        match decode(f, Corner::default()) {
            Ok(Decoded {
                message: Message::HostControl(h),
                counter,
            }) => (h, counter),
            other => panic!("not HOST_CONTROL: {other:?}"),
        }
    }

    /// docs/contract.md §3.3: blend weight 0–255 for W 0–1, body velocity in mm/s; the counter runs
    /// 0–15.
    #[test]
    fn frames_carry_the_weight_the_body_velocity_and_a_running_counter() {
        let mut node = HostNode::new(
            Corner::default(),
            Controller::parse("blend:0.5").expect("blend"),
        );
        let (h, c0) = decoded(&node.frame(-0.1234, false));
        assert_eq!(h.mode, WireMode::Blend);
        assert!(h.blend_weight == 127 || h.blend_weight == 128, "{h:?}");
        assert_eq!(h.body_velocity_mmps, -123);
        assert!(h.enable && !h.fault_reset);
        assert_eq!(c0, 0);
        for k in 1..20u8 {
            assert_eq!(decoded(&node.frame(0.0, k == 3)).1, k & 0x0F);
        }
        let mut full = HostNode::new(Corner::default(), Controller::Blend(1.0));
        assert_eq!(decoded(&full.frame(0.0, false)).0.blend_weight, 255);
        let mut sky = HostNode::new(Corner::default(), Controller::Skyhook);
        let (h, _) = decoded(&sky.frame(1e6, true));
        assert_eq!(
            (h.mode, h.body_velocity_mmps, h.fault_reset),
            (WireMode::Skyhook, 32767, true)
        );
        assert_eq!(decoded(&sky.frame(f64::NAN, false)).0.body_velocity_mmps, 0);
    }
}
