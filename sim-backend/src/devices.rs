//! `hal` devices over a shared [`World`]: the same mission code drives these
//! in CI and the real drivers on the boat.

use std::cell::RefCell;
use std::rc::Rc;

use hal::{
    Clock, ErrorType, Gnss, GnssFix, Imu, ImuSample, ObjectFix, ObjectTracker, ThrustCommand,
    ThrustLimits, Timestamp, Uav, UavLink, UavParameters, UavSetpoint, UavState, UsvThrusters,
};

use crate::world::World;
use crate::SimError;

type Shared = Rc<RefCell<World>>;

fn with<T>(w: &Shared, f: impl FnOnce(&mut World) -> T) -> Result<T, SimError> {
    let mut g = w.try_borrow_mut().map_err(|_| SimError::Busy)?;
    Ok(f(&mut g))
}

/// Owner of the world and factory of its devices. Single-threaded by design:
/// the simulated loop steps the world between device calls.
#[derive(Debug, Clone)]
pub struct Sim {
    world: Shared,
    clock: Rc<std::cell::Cell<u64>>,
}

impl Sim {
    pub fn new(world: World) -> Self {
        Sim {
            clock: world.clock_cell(),
            world: Rc::new(RefCell::new(world)),
        }
    }

    /// Direct access to the world (stepping, ground truth, fault injection).
    pub fn world(&self) -> std::cell::RefMut<'_, World> {
        self.world.borrow_mut()
    }

    pub fn clock(&self) -> SimClock {
        SimClock(self.clock.clone())
    }
    pub fn gnss(&self) -> SimGnss {
        SimGnss(self.world.clone())
    }
    pub fn imu(&self) -> SimImu {
        SimImu(self.world.clone())
    }
    pub fn tracker(&self) -> SimTracker {
        SimTracker(self.world.clone())
    }
    pub fn thrusters(&self) -> SimThrusters {
        SimThrusters(self.world.clone())
    }
    pub fn uav(&self) -> SimUav {
        SimUav {
            world: self.world.clone(),
        }
    }
}

/// The world's clock: advances only when the world steps.
#[derive(Debug, Clone)]
pub struct SimClock(Rc<std::cell::Cell<u64>>);

impl Clock for SimClock {
    fn now(&self) -> Timestamp {
        Timestamp::from_nanos(self.0.get())
    }
}

#[derive(Debug, Clone)]
pub struct SimGnss(Shared);
impl ErrorType for SimGnss {
    type Error = SimError;
}
impl Gnss for SimGnss {
    fn poll_fix(&mut self) -> Result<Option<GnssFix>, SimError> {
        with(&self.0, |w| w.sensors.take_gnss())
    }
}

#[derive(Debug, Clone)]
pub struct SimImu(Shared);
impl ErrorType for SimImu {
    type Error = SimError;
}
impl Imu for SimImu {
    fn poll_sample(&mut self) -> Result<Option<ImuSample>, SimError> {
        with(&self.0, |w| w.sensors.take_imu())
    }
}

#[derive(Debug, Clone)]
pub struct SimTracker(Shared);
impl ErrorType for SimTracker {
    type Error = SimError;
}
impl ObjectTracker for SimTracker {
    fn poll_fix(&mut self) -> Result<Option<ObjectFix>, SimError> {
        with(&self.0, |w| w.sensors.take_tracker())
    }
}

/// The WAM-V's thrusters: newtons in, VRX commands to the simulated engines,
/// through the inverse of VRX's curve as the real driver does.
#[derive(Debug, Clone)]
pub struct SimThrusters(Shared);
impl ErrorType for SimThrusters {
    type Error = SimError;
}
impl UsvThrusters for SimThrusters {
    fn limits(&self) -> ThrustLimits {
        self.0
            .try_borrow()
            .map(|w| {
                let c = &w.config().usv.thrust_curve;
                ThrustLimits {
                    max_forward_n: c.reachable_forward_n(),
                    max_reverse_n: c.reachable_reverse_n(),
                }
            })
            .unwrap_or(ThrustLimits {
                max_forward_n: 0.0,
                max_reverse_n: 0.0,
            })
    }

    fn set_thrust(&mut self, cmd: ThrustCommand) -> Result<(), SimError> {
        let limits = self.limits();
        for (side, t) in [("port", cmd.port_n), ("starboard", cmd.starboard_n)] {
            if !limits.contains(t) {
                return Err(SimError::OutOfRange(format!(
                    "{side} thrust {t} N outside [{}, {}] N",
                    limits.max_reverse_n, limits.max_forward_n
                )));
            }
        }
        with(&self.0, |w| {
            let c = w.config().usv.thrust_curve;
            w.set_thruster_commands(c.command_for(cmd.port_n), c.command_for(cmd.starboard_n));
        })
    }
}

/// The simulated multirotor behind a PX4-like interface.
#[derive(Debug, Clone)]
pub struct SimUav {
    world: Shared,
}

impl SimUav {
    /// Cuts or restores the command link (fault injection; the same as
    /// [`World::set_uav_link`]). With the link down, commands fail with
    /// `LinkLost` and the vehicle, like PX4 after COM_OF_LOSS_T, falls back as its parameters say.
    pub fn set_link(&mut self, up: bool) -> Result<(), SimError> {
        with(&self.world, |w| w.set_uav_link(up))
    }

    /// The vehicle heard (the downlink): without it the driver knows the
    /// link lost, as MAVLink's does from the missing heartbeats, and sends
    /// nothing.
    fn up(&self) -> Result<(), SimError> {
        let up = self
            .world
            .try_borrow()
            .map_err(|_| SimError::Busy)?
            .uav_downlink_up();
        if up {
            Ok(())
        } else {
            Err(SimError::LinkLost)
        }
    }

    /// What is sent reaches the vehicle (the uplink): a radio does not
    /// know when it does not, so a lost command is no error.
    fn reaches(&self) -> bool {
        self.world.try_borrow().is_ok_and(|w| w.uav_uplink_up())
    }
}

impl ErrorType for SimUav {
    type Error = SimError;
}

/// The simulated PX4's parameters, as its parameter protocol has them.
impl UavParameters for SimUav {
    fn parameter(&mut self, name: &str) -> Result<f64, SimError> {
        self.up()?;
        with(&self.world, |w| w.uav_params().get(name))?
            .ok_or_else(|| SimError::OutOfRange(format!("no PX4 parameter {name}")))
    }

    fn set_parameter(&mut self, name: &str, value: f64) -> Result<f64, SimError> {
        self.up()?;
        with(&self.world, |w| w.uav_set_param(name, value))?
            .map_err(|e| SimError::OutOfRange(e.to_string()))
    }
}

impl Uav for SimUav {
    fn state(&mut self) -> Result<UavState, SimError> {
        self.up()?;
        if !with(&self.world, |w| w.uav_gnss_fix())? {
            return Err(SimError::NoFix);
        }
        with(&self.world, |w| {
            let e = w.uav_estimate();
            UavState {
                // When it is read, as a receiver stamps a message: the
                // estimate's own age is not known to the reader (no time
                // sync), over MAVLink or here.
                stamp: w.time(),
                position: e.position,
                velocity: e.velocity,
                yaw_rad: w.uav_attitude_rad().2,
                armed: w.uav_armed(),
                mode: w.uav_mode(),
                link: UavLink::Up,
                landed: w.uav_landed(),
                battery_fraction: Some(w.uav_battery_fraction()),
            }
        })
    }

    fn arm(&mut self) -> Result<(), SimError> {
        self.up()?;
        if !self.reaches() {
            return Ok(());
        }
        with(&self.world, |w| w.uav_arm())?
    }

    fn request_offboard(&mut self) -> Result<(), SimError> {
        self.up()?;
        if !self.reaches() {
            return Ok(());
        }
        with(&self.world, |w| w.uav_request_offboard())?
    }

    fn send_setpoint(&mut self, sp: &UavSetpoint) -> Result<(), SimError> {
        self.up()?;
        if !sp.is_finite() {
            return Err(SimError::OutOfRange(format!("non-finite setpoint {sp:?}")));
        }
        if !self.reaches() {
            return Ok(());
        }
        with(&self.world, |w| w.uav_setpoint(sp))
    }

    fn hold(&mut self) -> Result<(), SimError> {
        self.up()?;
        if !self.reaches() {
            return Ok(());
        }
        with(&self.world, |w| w.uav_hold())
    }

    fn land(&mut self) -> Result<(), SimError> {
        self.up()?;
        if !self.reaches() {
            return Ok(());
        }
        with(&self.world, |w| w.uav_land())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{InitialState, Presence};

    #[test]
    fn the_clock_reads_the_world_time_while_the_world_is_borrowed() {
        let cfg = config::Config::default();
        let init = InitialState::towing(&cfg, hal::EnuPoint::new(0.0, 0.0, 0.3), 0.0, 3.0, 0.05);
        let presence = Presence {
            object: true,
            usv: true,
            uav: false,
        };
        let Ok(world) = World::new(&cfg, presence, &init) else {
            panic!("the default world builds");
        };
        let sim = Sim::new(world);
        let clock = sim.clock();
        sim.world().advance_to(Timestamp::from_nanos(50_000_000));
        let held = sim.world();
        assert_eq!(clock.now(), held.time());
        assert_eq!(clock.now().as_nanos(), 50_000_000);
    }
}
