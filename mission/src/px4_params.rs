//! The PX4 parameters a tethered UAV depends on: what PX4 does when the
//! commander goes quiet. Its defaults suit a free multicopter: on offboard
//! loss without RC it takes NAV_RCL_ACT, Return, and climbs to
//! RTL_RETURN_ALT with the line attached. Checked (or set) once at
//! start-up, on the simulated vehicle and on PX4 alike. Meanings from
//! PX4-Autopilot main's `commander/failsafe/failsafe.cpp` and the
//! parameters' definitions; docs/field.md has the operator's table.

use config::Px4ParamPolicy;
use hal::UavParameters;

/// One parameter: the values that are safe, and the one set when not.
#[derive(Debug, Clone, Copy)]
pub struct Rule {
    pub name: &'static str,
    pub safe: fn(f64) -> bool,
    pub set_to: f64,
    pub why: &'static str,
}

/// The rules, each PX4 parameter once.
pub const RULES: [Rule; 4] = [
    Rule {
        name: "COM_OF_LOSS_T",
        // At least three of our 20 Hz setpoints, at most 2 s flown on the
        // last setpoint's velocity.
        safe: |v| (0.15..=2.0).contains(&v),
        set_to: 1.0,
        why: "offboard loss after this long without setpoints: 0.15-2 s",
    },
    Rule {
        name: "COM_OBL_RC_ACT",
        // Position, Altitude, Stabilized (a pilot's, or NAV_RCL_ACT's action
        // without RC) or Hold; never Return, Land, Terminate or Disarm.
        safe: |v| [0.0, 1.0, 2.0, 5.0].contains(&v),
        set_to: 5.0,
        why: "offboard loss falls back to this: Hold (5) or a pilot's mode, never Return (3), Land (4), Terminate or Disarm",
    },
    Rule {
        name: "NAV_RCL_ACT",
        safe: |v| v == 1.0 || v == 7.0,
        set_to: 1.0,
        why: "offboard loss without RC takes this action: only Hold (1, or 7 on PX4 1.18); Return climbs on the line, Land goes into the water, disabled (0) takes none",
    },
    Rule {
        name: "NAV_DLL_ACT",
        safe: |v| v == 0.0 || v == 1.0,
        set_to: 1.0,
        why: "ground-station loss: off (0) or Hold (1), never Return or Land",
    },
];

/// What start-up found wrong, each parameter by name.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum Px4ParamError {
    #[error("PX4 parameters unsafe for a tethered UAV (set them, or [uav_link] px4_parameters = \"set\"): {}", list(.0))]
    Unsafe(Vec<Finding>),
    #[error("PX4 parameter {name}: {why}")]
    Link { name: String, why: String },
}

#[derive(Debug, Clone, PartialEq)]
pub struct Finding {
    pub name: &'static str,
    pub value: f64,
    pub why: &'static str,
}

fn list(f: &[Finding]) -> String {
    f.iter()
        .map(|f| format!("{} = {} ({})", f.name, f.value, f.why))
        .collect::<Vec<_>>()
        .join("; ")
}

/// A parameter changed at start-up: its name, the value found, the value set.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Change {
    pub name: &'static str,
    pub from: f64,
    pub to: f64,
}

/// Reads every rule's parameter; with `Set` writes the unsafe ones (and
/// checks the vehicle's answer), with `Check` refuses naming each.
pub fn prepare<P: UavParameters>(
    uav: &mut P,
    policy: Px4ParamPolicy,
) -> Result<Vec<Change>, Px4ParamError> {
    let link = |name: &str, e: P::Error| Px4ParamError::Link {
        name: name.into(),
        why: e.to_string(),
    };
    let mut unsafe_ = Vec::new();
    for r in RULES {
        let value = uav.parameter(r.name).map_err(|e| link(r.name, e))?;
        if !(r.safe)(value) {
            unsafe_.push((r, value));
        }
    }
    if policy == Px4ParamPolicy::Check && !unsafe_.is_empty() {
        let found = unsafe_.iter().map(|(r, value)| Finding {
            name: r.name,
            value: *value,
            why: r.why,
        });
        return Err(Px4ParamError::Unsafe(found.collect()));
    }
    unsafe_.iter().map(|(r, from)| set(uav, r, *from)).collect()
}

fn set<P: UavParameters>(uav: &mut P, r: &Rule, from: f64) -> Result<Change, Px4ParamError> {
    let (name, to) = (r.name, r.set_to);
    let got = uav
        .set_parameter(name, to)
        .map_err(|e| Px4ParamError::Link {
            name: name.into(),
            why: format!("set to {to}: {e}"),
        })?;
    if (got - to).abs() > 1e-6 * to.abs().max(1.0) {
        return Err(Px4ParamError::Link {
            name: name.into(),
            why: format!("set to {to}, the vehicle reports {got}"),
        });
    }
    tracing::warn!(
        name = name,
        from = from,
        to,
        "PX4 parameter set for a tethered UAV"
    );
    Ok(Change { name, from, to })
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::collections::BTreeMap;

    /// A vehicle with PX4's defaults for the rules' parameters.
    struct Fake(BTreeMap<&'static str, f64>, bool);

    impl hal::ErrorType for Fake {
        type Error = hal::ErrorKind;
    }

    impl UavParameters for Fake {
        fn parameter(&mut self, name: &str) -> Result<f64, hal::ErrorKind> {
            self.0.get(name).copied().ok_or(hal::ErrorKind::Other)
        }
        fn set_parameter(&mut self, name: &str, value: f64) -> Result<f64, hal::ErrorKind> {
            let v = self.0.get_mut(name).ok_or(hal::ErrorKind::Other)?;
            if !self.1 {
                *v = value;
            }
            Ok(*v)
        }
    }

    fn px4_defaults() -> Fake {
        let m = [
            ("COM_OF_LOSS_T", 1.0),
            ("COM_OBL_RC_ACT", 0.0),
            ("NAV_RCL_ACT", 2.0),
            ("NAV_DLL_ACT", 0.0),
        ];
        Fake(m.into_iter().collect(), false)
    }

    #[test]
    fn px4s_defaults_are_refused_naming_the_rc_loss_action() {
        let e = prepare(&mut px4_defaults(), Px4ParamPolicy::Check).unwrap_err();
        let Px4ParamError::Unsafe(f) = &e else {
            panic!("{e}");
        };
        assert_eq!(
            f.iter().map(|f| f.name).collect::<Vec<_>>(),
            ["NAV_RCL_ACT"]
        );
        assert!(e.to_string().contains("NAV_RCL_ACT = 2"), "{e}");
    }

    #[test]
    fn set_writes_only_what_is_unsafe_and_then_all_is_safe() {
        let mut v = px4_defaults();
        v.0.insert("COM_OBL_RC_ACT", 3.0);
        let changes = prepare(&mut v, Px4ParamPolicy::Set).unwrap();
        let names: Vec<_> = changes.iter().map(|c| (c.name, c.from, c.to)).collect();
        assert_eq!(
            names,
            [("COM_OBL_RC_ACT", 3.0, 5.0), ("NAV_RCL_ACT", 2.0, 1.0)]
        );
        assert_eq!(prepare(&mut v, Px4ParamPolicy::Check), Ok(Vec::new()));
    }

    #[test]
    fn a_vehicle_that_ignores_a_set_is_an_error() {
        let mut v = px4_defaults();
        v.1 = true;
        let e = prepare(&mut v, Px4ParamPolicy::Set).unwrap_err();
        assert!(e.to_string().contains("reports 2"), "{e}");
        v.0.remove("NAV_DLL_ACT");
        v.1 = false;
        let e = prepare(&mut v, Px4ParamPolicy::Set).unwrap_err();
        assert!(e.to_string().contains("NAV_DLL_ACT"), "{e}");
    }
}
