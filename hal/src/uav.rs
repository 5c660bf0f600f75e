//! A PX4-like multirotor: state in ENU, mode and link status, setpoints.

use crate::clock::Timestamp;
use crate::error::ErrorType;
use crate::frame::{EnuPoint, EnuVector};

/// Flight mode as far as the team cares.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum UavMode {
    /// Following our setpoints.
    Offboard,
    /// Holding position on its own (PX4 Hold / Loiter / Position).
    Hold,
    Landing,
    /// Any mode we did not ask for (a pilot's manual mode, return to launch...).
    Other,
}

/// Health of the command link.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum UavLink {
    /// Heartbeats and state arriving.
    Up,
    /// Nothing heard for longer than the link's timeout.
    Lost,
}

/// The UAV's own estimate of itself.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct UavState {
    pub stamp: Timestamp,
    pub position: EnuPoint,
    pub velocity: EnuVector,
    pub yaw_rad: f64,
    pub armed: bool,
    pub mode: UavMode,
    pub link: UavLink,
    pub landed: bool,
    /// Remaining battery, 0..1, when known.
    pub battery_fraction: Option<f64>,
}

/// A trajectory point for the UAV's position controller.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct UavSetpoint {
    pub position: EnuPoint,
    pub velocity: Option<EnuVector>,
    /// Acceleration feedforward, m/s^2 (never a force: PX4 rejects those).
    pub acceleration: Option<EnuVector>,
    /// Heading to hold; `None` keeps the current one.
    pub yaw_rad: Option<f64>,
}

impl UavSetpoint {
    /// Hold `position`: no velocity or acceleration feedforward, heading kept.
    pub fn hold_at(position: EnuPoint) -> Self {
        UavSetpoint {
            position,
            velocity: None,
            acceleration: None,
            yaw_rad: None,
        }
    }

    pub fn is_finite(&self) -> bool {
        self.position.is_finite()
            && self.velocity.is_none_or(|v| v.is_finite())
            && self.acceleration.is_none_or(|a| a.is_finite())
            && self.yaw_rad.is_none_or(f64::is_finite)
    }
}

/// A PX4-like UAV.
///
/// Requests (`arm`, `request_offboard`, `hold`, `land`) return once sent; their
/// outcome is seen in the next [`Uav::state`]. A `Released` error means the
/// vehicle must no longer be commanded (failsafe, a pilot took over).
pub trait Uav: ErrorType {
    /// The latest state; `LinkLost` if nothing fresh has been heard.
    fn state(&mut self) -> Result<UavState, Self::Error>;
    fn arm(&mut self) -> Result<(), Self::Error>;
    /// Asks for OFFBOARD; PX4 accepts only after a setpoint stream.
    fn request_offboard(&mut self) -> Result<(), Self::Error>;
    fn send_setpoint(&mut self, setpoint: &UavSetpoint) -> Result<(), Self::Error>;
    fn hold(&mut self) -> Result<(), Self::Error>;
    fn land(&mut self) -> Result<(), Self::Error>;
    /// Why the vehicle last refused a command, in its own words where it
    /// gave them (PX4's STATUSTEXT); `None` when it has refused nothing.
    fn last_refusal(&mut self) -> Option<String> {
        None
    }
    /// How long a setpoint takes to reach the vehicle, s (half a measured
    /// round trip); 0 when not known. The commander sends the plan's point
    /// for when it lands.
    fn uplink_delay_s(&mut self) -> f64 {
        0.0
    }
}

/// A flight controller's named parameters (PX4's parameter protocol).
///
/// Unlike [`Uav`]'s calls these may block for a round trip on the link:
/// they are for start-up, never the control loop.
pub trait UavParameters: ErrorType {
    /// The parameter's value (an integer parameter as a whole number).
    fn parameter(&mut self, name: &str) -> Result<f64, Self::Error>;
    /// Sets it; the value the vehicle reports back.
    fn set_parameter(&mut self, name: &str, value: f64) -> Result<f64, Self::Error>;
}

impl<T: UavParameters + ?Sized> UavParameters for &mut T {
    fn parameter(&mut self, name: &str) -> Result<f64, Self::Error> {
        (**self).parameter(name)
    }
    fn set_parameter(&mut self, name: &str, value: f64) -> Result<f64, Self::Error> {
        (**self).set_parameter(name, value)
    }
}

impl<T: Uav + ?Sized> Uav for &mut T {
    fn state(&mut self) -> Result<UavState, Self::Error> {
        (**self).state()
    }
    fn arm(&mut self) -> Result<(), Self::Error> {
        (**self).arm()
    }
    fn request_offboard(&mut self) -> Result<(), Self::Error> {
        (**self).request_offboard()
    }
    fn send_setpoint(&mut self, setpoint: &UavSetpoint) -> Result<(), Self::Error> {
        (**self).send_setpoint(setpoint)
    }
    fn hold(&mut self) -> Result<(), Self::Error> {
        (**self).hold()
    }
    fn land(&mut self) -> Result<(), Self::Error> {
        (**self).land()
    }
    fn last_refusal(&mut self) -> Option<String> {
        (**self).last_refusal()
    }
    fn uplink_delay_s(&mut self) -> f64 {
        (**self).uplink_delay_s()
    }
}

/// The absence of a UAV, for loops that run without one (usv-only mode):
/// `Option::<&mut NoUav>::None`. Uninhabited, so none of its methods can run.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum NoUav {}

impl ErrorType for NoUav {
    type Error = crate::error::ErrorKind;
}

impl UavParameters for NoUav {
    fn parameter(&mut self, _: &str) -> Result<f64, Self::Error> {
        match *self {}
    }
    fn set_parameter(&mut self, _: &str, _: f64) -> Result<f64, Self::Error> {
        match *self {}
    }
}

impl Uav for NoUav {
    fn state(&mut self) -> Result<UavState, Self::Error> {
        match *self {}
    }
    fn arm(&mut self) -> Result<(), Self::Error> {
        match *self {}
    }
    fn request_offboard(&mut self) -> Result<(), Self::Error> {
        match *self {}
    }
    fn send_setpoint(&mut self, _: &UavSetpoint) -> Result<(), Self::Error> {
        match *self {}
    }
    fn hold(&mut self) -> Result<(), Self::Error> {
        match *self {}
    }
    fn land(&mut self) -> Result<(), Self::Error> {
        match *self {}
    }
}
