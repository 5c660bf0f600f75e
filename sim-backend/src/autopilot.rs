//! PX4's commander as the team meets it: its parameters, the mode its user
//! (a pilot or the companion computer) asked for, and the failsafe's mode
//! fallback while the offboard signal is lost. From PX4-Autopilot main:
//! - the signal: lost without a setpoint for `COM_OF_LOSS_T`
//!   (`commander/HealthAndArmingChecks/checks/offboardCheck.cpp`);
//! - the fallback: `Failsafe::checkModeFallback` and
//!   `fromOffboardLossActParam` (`commander/failsafe/failsafe.cpp`): the
//!   `COM_OBL_RC_ACT` mode; a manual one (Position, Altitude, Stabilized)
//!   without RC becomes `NAV_RCL_ACT`'s action (`fromNavDllOrRclActParam`,
//!   `manualControlLossFallbackAction`); no action leaves a mode that cannot
//!   run, so Return. A mode fallback clears when its condition clears: the
//!   vehicle is back in OFFBOARD with the first fresh setpoint;
//! - mode changes: any while disarmed, OFFBOARD armed only with the signal
//!   (`UserModeIntention::change`, the mode requirements);
//! - a position gone invalid (EKF2 without aiding for `EKF2_NOAID_TOUT`):
//!   OFFBOARD's position setpoints cannot run, `checkModeFallback` takes
//!   Return, which cannot run without a position either, nor can Land; the
//!   framework's next is Descend (down on the altitude estimate alone,
//!   level). Cleared when the position is valid again.
//!
//! The RC-loss failsafe proper (NAV_RCL_ACT when RC fails in flight) is not
//! modelled: an RC is either connected the whole run or absent from arming,
//! and PX4 ignores a loss it armed with (`_manual_control_lost_at_arming`).

/// A parameter's type as PX4 declares it (PARAM_VALUE's param_type).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ParamKind {
    Int32,
    Float,
}

/// One parameter the simulated commander knows: name, type, PX4 main's
/// default (its `module.yaml` / `*_params.c`).
#[derive(Debug, Clone, Copy)]
pub struct ParamDef {
    pub name: &'static str,
    pub kind: ParamKind,
    pub default: f64,
}

const fn int(name: &'static str, default: f64) -> ParamDef {
    ParamDef {
        name,
        kind: ParamKind::Int32,
        default,
    }
}

const fn float(name: &'static str, default: f64) -> ParamDef {
    ParamDef {
        name,
        kind: ParamKind::Float,
        default,
    }
}

/// The parameters this vehicle has, in PARAM_REQUEST_LIST's order.
pub const PARAMS: [ParamDef; 9] = [
    float("COM_OF_LOSS_T", 1.0),
    int("COM_OBL_RC_ACT", 0.0),
    int("NAV_RCL_ACT", 2.0),
    int("COM_RCL_EXCEPT", 0.0),
    int("NAV_DLL_ACT", 0.0),
    float("COM_FAIL_ACT_T", 5.0),
    float("RTL_RETURN_ALT", 60.0),
    float("COM_DISARM_PRFLT", 10.0),
    // µs, as PX4 declares it (ekf2_params.c).
    int("EKF2_NOAID_TOUT", 5_000_000.0),
];

/// PX4's navigation states the simulated vehicle can be in.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum NavState {
    Offboard,
    /// AUTO_LOITER: PX4's Hold.
    Loiter,
    Land,
    /// AUTO_RTL: climb to RTL_RETURN_ALT, fly home, land.
    Return,
    /// A pilot's modes; with centred sticks Position holds, Altitude and
    /// Stabilized keep the height and drift.
    Position,
    Altitude,
    Stabilized,
    /// Motors off (Terminate, Disarm).
    Termination,
    /// Down at the landing speed on the altitude estimate alone, level (no
    /// position to hold): PX4's last mode before termination.
    Descend,
}

/// A value out of a parameter's range, or a name PX4 does not have.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ParamError {
    #[error("no parameter {0}")]
    Unknown(String),
    #[error("{name} = {value}: not a valid value")]
    Invalid { name: String, value: f64 },
}

/// The parameters' current values.
#[derive(Debug, Clone, PartialEq)]
pub struct Px4Params {
    values: [f64; PARAMS.len()],
}

impl Default for Px4Params {
    fn default() -> Self {
        Px4Params {
            values: PARAMS.map(|p| p.default),
        }
    }
}

fn index_of(name: &str) -> Option<usize> {
    PARAMS.iter().position(|p| p.name == name)
}

impl Px4Params {
    /// PX4's defaults with `overrides` on top (the world's configuration).
    pub fn with(overrides: &std::collections::BTreeMap<String, f64>) -> Result<Self, ParamError> {
        let mut p = Px4Params::default();
        for (name, value) in overrides {
            p.set(name, *value)?;
        }
        Ok(p)
    }

    pub fn index_of(&self, name: &str) -> Option<usize> {
        index_of(name)
    }

    /// How many parameters the vehicle has.
    pub fn len(&self) -> usize {
        self.values.len()
    }

    pub fn is_empty(&self) -> bool {
        self.values.is_empty()
    }

    pub fn get(&self, name: &str) -> Option<f64> {
        index_of(name).and_then(|i| self.values.get(i).copied())
    }

    /// The value at PARAM_REQUEST_LIST's index.
    pub fn at(&self, index: usize) -> Option<(ParamDef, f64)> {
        Some((*PARAMS.get(index)?, *self.values.get(index)?))
    }

    /// Sets a parameter; an integer parameter takes whole values only.
    pub fn set(&mut self, name: &str, value: f64) -> Result<f64, ParamError> {
        let i = index_of(name).ok_or_else(|| ParamError::Unknown(name.into()))?;
        let whole = PARAMS[i].kind == ParamKind::Float || value.fract() == 0.0;
        if !value.is_finite() || !whole || value < 0.0 {
            return Err(ParamError::Invalid {
                name: name.into(),
                value,
            });
        }
        if let Some(v) = self.values.get_mut(i) {
            *v = value;
        }
        Ok(value)
    }

    fn int(&self, name: &str) -> i64 {
        #[allow(clippy::cast_possible_truncation)]
        let v = self.get(name).unwrap_or(0.0).round() as i64;
        v
    }

    /// COM_OF_LOSS_T, ns.
    pub fn offboard_loss_ns(&self) -> u64 {
        #[allow(clippy::cast_possible_truncation, clippy::cast_sign_loss)]
        let ns = (self.get("COM_OF_LOSS_T").unwrap_or(1.0) * 1e9).round() as u64;
        ns
    }

    /// How long EKF2 dead reckons before its position is invalid, s.
    pub fn no_aiding_timeout_s(&self) -> f64 {
        self.get("EKF2_NOAID_TOUT").unwrap_or(5e6) * 1e-6
    }

    pub fn return_altitude_m(&self) -> f64 {
        self.get("RTL_RETURN_ALT").unwrap_or(60.0)
    }

    /// What PX4 flies when the offboard signal is lost in OFFBOARD
    /// (`checkModeFallback`), with or without an RC.
    pub fn offboard_loss_mode(&self, rc_connected: bool) -> NavState {
        let manual = match self.int("COM_OBL_RC_ACT") {
            1 => NavState::Altitude,
            2 => NavState::Stabilized,
            3 => return NavState::Return,
            4 => return NavState::Land,
            5 => return NavState::Loiter,
            6 | 7 => return NavState::Termination,
            _ => NavState::Position,
        };
        if rc_connected {
            return manual;
        }
        // manualControlLossFallbackAction: NAV_RCL_ACT's action
        // (fromNavDllOrRclActParam); 7 (Hold without a failsafe) holds
        // (PX4 1.18). 0 (disabled) takes no action: taken here as the worst
        // case, Return (OFFBOARD cannot run without its signal), and
        // refused by `mission::px4_params` either way.
        match self.int("NAV_RCL_ACT") {
            1 | 7 => NavState::Loiter,
            3 => NavState::Land,
            5 | 6 => NavState::Termination,
            _ => NavState::Return,
        }
    }
}

/// The commander's mode logic: what the user asked for, and the fallback
/// that overrides it while the offboard signal is lost.
#[derive(Debug, Clone)]
pub struct Autopilot {
    pub params: Px4Params,
    pub rc_connected: bool,
    intended: NavState,
    fallback: Option<NavState>,
}

impl Autopilot {
    pub fn new(params: Px4Params, rc_connected: bool) -> Self {
        Autopilot {
            params,
            rc_connected,
            intended: NavState::Loiter,
            fallback: None,
        }
    }

    /// The mode flown now.
    pub fn nav_state(&self) -> NavState {
        self.fallback.unwrap_or(self.intended)
    }

    /// A mode asked for by a command or a pilot: it replaces the user's
    /// intention and ends any fallback. OFFBOARD armed needs the signal.
    pub fn request(
        &mut self,
        mode: NavState,
        armed: bool,
        signal: bool,
    ) -> Result<(), &'static str> {
        if mode == NavState::Offboard && armed && !signal {
            return Err("no offboard setpoint within COM_OF_LOSS_T");
        }
        self.force(mode);
        Ok(())
    }

    /// A mode that needs nothing the vehicle may lack (Hold, Land, Return,
    /// a pilot's): taken at once, ending any fallback.
    pub fn force(&mut self, mode: NavState) {
        self.intended = mode;
        self.fallback = None;
    }

    /// One failsafe update: the fallback while OFFBOARD is intended and the
    /// signal or the position is lost (armed only), cleared when it is
    /// back. Returns the new mode when it changed.
    pub fn update(&mut self, armed: bool, signal: bool, position: bool) -> Option<NavState> {
        let before = self.nav_state();
        let offboard = armed && self.intended == NavState::Offboard;
        self.fallback = match self.intended {
            _ if !armed || position => None,
            // Position mode falls to Altitude; the others that hold a
            // position (Return and Land too) to Descend.
            NavState::Position => Some(NavState::Altitude),
            NavState::Offboard | NavState::Loiter | NavState::Return | NavState::Land => {
                Some(NavState::Descend)
            }
            _ => None,
        };
        if self.fallback.is_none() && offboard && !signal {
            self.fallback = Some(self.params.offboard_loss_mode(self.rc_connected));
        }
        // The signal's fallback may itself need a position.
        if !position
            && matches!(
                self.fallback,
                Some(NavState::Loiter | NavState::Return | NavState::Land)
            )
        {
            self.fallback = Some(NavState::Descend);
        }
        let now = self.nav_state();
        (now != before).then_some(now)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::collections::BTreeMap;

    fn params(pairs: &[(&str, f64)]) -> Px4Params {
        let m: BTreeMap<String, f64> = pairs.iter().map(|(k, v)| ((*k).into(), *v)).collect();
        Px4Params::with(&m).unwrap()
    }

    #[test]
    fn px4s_defaults_return_without_rc_and_hold_in_position_with_it() {
        let p = Px4Params::default();
        assert_eq!(p.offboard_loss_mode(false), NavState::Return);
        assert_eq!(p.offboard_loss_mode(true), NavState::Position);
    }

    #[test]
    fn the_tethered_settings_hold_either_way() {
        let p = params(&[("COM_OBL_RC_ACT", 5.0), ("NAV_RCL_ACT", 1.0)]);
        assert_eq!(p.offboard_loss_mode(false), NavState::Loiter);
        assert_eq!(p.offboard_loss_mode(true), NavState::Loiter);
        // A manual fallback without RC takes NAV_RCL_ACT's action ...
        let p = params(&[("NAV_RCL_ACT", 1.0)]);
        assert_eq!(p.offboard_loss_mode(false), NavState::Loiter);
        // ... and none at all (disabled) leaves OFFBOARD unable to run: Return.
        let p = params(&[("NAV_RCL_ACT", 0.0)]);
        assert_eq!(p.offboard_loss_mode(false), NavState::Return);
        let p = params(&[("COM_OBL_RC_ACT", 4.0)]);
        assert_eq!(p.offboard_loss_mode(true), NavState::Land);
    }

    #[test]
    fn a_fallback_clears_when_the_signal_returns_and_a_request_ends_it() {
        let mut a = Autopilot::new(Px4Params::default(), false);
        assert!(a.request(NavState::Offboard, true, false).is_err());
        a.request(NavState::Offboard, true, true).unwrap();
        assert_eq!(a.update(true, false, true), Some(NavState::Return));
        assert_eq!(a.update(true, false, true), None, "no change while lost");
        assert_eq!(a.update(true, true, true), Some(NavState::Offboard));
        assert_eq!(a.update(true, false, true), Some(NavState::Return));
        a.request(NavState::Position, true, false).unwrap();
        assert_eq!(a.update(true, true, true), None, "the pilot's mode stays");
        assert_eq!(a.nav_state(), NavState::Position);
        // Disarmed: any mode, and no failsafe.
        a.request(NavState::Offboard, false, false).unwrap();
        assert_eq!(a.update(false, false, true), None);
    }

    #[test]
    fn without_a_position_offboard_and_hold_descend_until_it_is_back() {
        let p = params(&[("NAV_RCL_ACT", 1.0)]);
        assert_eq!(p.no_aiding_timeout_s(), 5.0);
        let mut a = Autopilot::new(p, false);
        a.request(NavState::Offboard, true, true).unwrap();
        assert_eq!(a.update(true, true, false), Some(NavState::Descend));
        // Signal lost too: Hold cannot run without a position either.
        assert_eq!(a.update(true, false, false), None);
        assert_eq!(a.update(true, false, true), Some(NavState::Loiter));
        assert_eq!(a.update(true, true, true), Some(NavState::Offboard));
        a.request(NavState::Position, true, true).unwrap();
        assert_eq!(a.update(true, true, false), Some(NavState::Altitude));
        assert_eq!(
            a.update(false, true, false),
            Some(NavState::Position),
            "disarmed"
        );
    }

    #[test]
    fn parameters_are_typed_and_named() {
        let mut p = Px4Params::default();
        assert!(matches!(
            p.set("NAV_RCL_ACT", 1.5),
            Err(ParamError::Invalid { .. })
        ));
        assert!(matches!(p.set("NO_SUCH", 1.0), Err(ParamError::Unknown(_))));
        assert_eq!(p.set("COM_OF_LOSS_T", 0.5), Ok(0.5));
        assert_eq!(p.offboard_loss_ns(), 500_000_000);
        assert_eq!(
            p.at(0).map(|(d, v)| (d.name, v)),
            Some(("COM_OF_LOSS_T", 0.5))
        );
    }
}
