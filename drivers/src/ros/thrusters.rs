//! `hal::UsvThrusters` on VRX's topics: newtons in, std_msgs/Float32 in
//! [-1, 1] out through the inverted VRX thrust curve.

use config::ThrustCurve;
use hal::{ErrorType, ThrustCommand, ThrustLimits};

use super::convert::thrust_cmd;
use super::msgs::std_msgs::Float32;

#[derive(Debug, thiserror::Error)]
pub enum ThrusterError {
    #[error("{side} thrust {value} N outside [{lo}, {hi}] N")]
    OutOfRange {
        side: &'static str,
        value: f64,
        lo: f64,
        hi: f64,
    },
    #[error("publish failed: {0}")]
    Publish(String),
}

impl hal::Error for ThrusterError {
    fn kind(&self) -> hal::ErrorKind {
        match self {
            ThrusterError::OutOfRange { .. } => hal::ErrorKind::OutOfRange,
            ThrusterError::Publish(_) => hal::ErrorKind::LinkLost,
        }
    }
}

pub struct RosThrusters {
    left: rosrust::Publisher<Float32>,
    right: rosrust::Publisher<Float32>,
    curve: ThrustCurve,
    /// Last commands sent, [-1, 1] (port, starboard).
    pub last_commands: (f64, f64),
}

impl std::fmt::Debug for RosThrusters {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("RosThrusters")
            .field("last_commands", &self.last_commands)
            .finish_non_exhaustive()
    }
}

impl RosThrusters {
    pub fn new(
        left: rosrust::Publisher<Float32>,
        right: rosrust::Publisher<Float32>,
        curve: ThrustCurve,
    ) -> Self {
        RosThrusters {
            left,
            right,
            curve,
            last_commands: (0.0, 0.0),
        }
    }
}

impl ErrorType for RosThrusters {
    type Error = ThrusterError;
}

/// What the VRX thrust curve reaches each way.
pub fn limits(curve: &ThrustCurve) -> ThrustLimits {
    ThrustLimits {
        max_forward_n: curve.reachable_forward_n(),
        max_reverse_n: curve.reachable_reverse_n(),
    }
}

/// The normalised commands for a thrust in newtons, port then starboard.
pub fn command_values(
    curve: &ThrustCurve,
    cmd: ThrustCommand,
) -> Result<(f64, f64), ThrusterError> {
    let l = limits(curve);
    for (side, value) in [("port", cmd.port_n), ("starboard", cmd.starboard_n)] {
        if !l.contains(value) {
            return Err(ThrusterError::OutOfRange {
                side,
                value,
                lo: l.max_reverse_n,
                hi: l.max_forward_n,
            });
        }
    }
    Ok((
        curve.command_for(cmd.port_n),
        curve.command_for(cmd.starboard_n),
    ))
}

/// The messages on VRX's left (port) and right (starboard) topics.
pub fn commands(
    curve: &ThrustCurve,
    cmd: ThrustCommand,
) -> Result<(Float32, Float32), ThrusterError> {
    command_values(curve, cmd).map(|(p, s)| (thrust_cmd(p), thrust_cmd(s)))
}

impl hal::UsvThrusters for RosThrusters {
    fn limits(&self) -> ThrustLimits {
        limits(&self.curve)
    }

    fn set_thrust(&mut self, cmd: ThrustCommand) -> Result<(), ThrusterError> {
        let (p, s) = command_values(&self.curve, cmd)?;
        self.send(thrust_cmd(p), thrust_cmd(s))
    }
}

impl RosThrusters {
    /// Publishes commands made by [`commands`]; port is VRX's "left".
    pub fn send(&mut self, left: Float32, right: Float32) -> Result<(), ThrusterError> {
        let values = (f64::from(left.data), f64::from(right.data));
        self.left
            .send(left)
            .map_err(|e| ThrusterError::Publish(e.to_string()))?;
        self.right
            .send(right)
            .map_err(|e| ThrusterError::Publish(e.to_string()))?;
        self.last_commands = values;
        Ok(())
    }
}
