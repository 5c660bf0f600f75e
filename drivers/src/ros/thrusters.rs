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

impl hal::UsvThrusters for RosThrusters {
    fn limits(&self) -> ThrustLimits {
        ThrustLimits {
            max_forward_n: self.curve.reachable_forward_n(),
            max_reverse_n: self.curve.reachable_reverse_n(),
        }
    }

    fn set_thrust(&mut self, cmd: ThrustCommand) -> Result<(), ThrusterError> {
        let l = self.limits();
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
        let (p, s) = (
            self.curve.command_for(cmd.port_n),
            self.curve.command_for(cmd.starboard_n),
        );
        // Port is VRX's "left" thruster.
        self.left
            .send(thrust_cmd(p))
            .map_err(|e| ThrusterError::Publish(e.to_string()))?;
        self.right
            .send(thrust_cmd(s))
            .map_err(|e| ThrusterError::Publish(e.to_string()))?;
        self.last_commands = (p, s);
        Ok(())
    }
}
