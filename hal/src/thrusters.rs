//! The USV's two stern thrusters, commanded in newtons.

use crate::error::ErrorType;

/// Port and starboard thrust, newtons, positive pushing the boat forward.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ThrustCommand {
    pub port_n: f64,
    pub starboard_n: f64,
}

impl ThrustCommand {
    pub const ZERO: ThrustCommand = ThrustCommand {
        port_n: 0.0,
        starboard_n: 0.0,
    };
}

/// What each thruster can deliver, newtons.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ThrustLimits {
    /// Largest forward thrust, > 0.
    pub max_forward_n: f64,
    /// Largest reverse thrust, as a negative number.
    pub max_reverse_n: f64,
}

impl ThrustLimits {
    pub fn contains(&self, thrust_n: f64) -> bool {
        thrust_n.is_finite() && thrust_n <= self.max_forward_n && thrust_n >= self.max_reverse_n
    }

    /// Saturates a thrust to the limits; NaN becomes zero.
    pub fn clamp(&self, thrust_n: f64) -> f64 {
        if thrust_n.is_nan() {
            0.0
        } else {
            thrust_n.clamp(self.max_reverse_n, self.max_forward_n)
        }
    }
}

/// The USV's port and starboard thrusters.
///
/// Contract: a command outside [`ThrustLimits`] (or non-finite) is refused
/// with an `OutOfRange` error and the previous command stays in force. The
/// hardware stops the engines by itself if commands stop arriving
/// (VRX: after 1 s), so callers send at their control rate.
pub trait UsvThrusters: ErrorType {
    fn limits(&self) -> ThrustLimits;
    fn set_thrust(&mut self, command: ThrustCommand) -> Result<(), Self::Error>;
}

impl<T: UsvThrusters + ?Sized> UsvThrusters for &mut T {
    fn limits(&self) -> ThrustLimits {
        (**self).limits()
    }
    fn set_thrust(&mut self, command: ThrustCommand) -> Result<(), Self::Error> {
        (**self).set_thrust(command)
    }
}
