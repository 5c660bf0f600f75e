//! The UAV at the core's cut: `RecordedUav` passes each call to the real
//! UAV and records it with its answer; `ReplayUav` answers the same calls
//! from a record and keeps what the replayed core sent.

use std::collections::VecDeque;

use hal::{ErrorType, Timestamp, Uav, UavSetpoint, UavState};

use super::record::{
    Answer, CoreItem, CoreLog, ErrorRecord, RecordedError, SetpointRecord, UavCall,
};

/// `uav` with every call recorded into `log` at `now`.
#[derive(Debug)]
pub struct RecordedUav<'a, U> {
    pub uav: &'a mut U,
    pub log: &'a CoreLog,
    pub now: Timestamp,
}

impl<U: Uav> RecordedUav<'_, U> {
    fn note(&self, call: UavCall) {
        self.log.item(self.now, &CoreItem::Uav { call });
    }
}

fn answer<T, U, E: hal::Error>(r: &Result<T, E>, f: impl FnOnce(&T) -> U) -> Answer<U> {
    r.as_ref().map(f).map_err(ErrorRecord::from)
}

impl<U: Uav> ErrorType for RecordedUav<'_, U> {
    type Error = U::Error;
}

impl<U: Uav> Uav for RecordedUav<'_, U> {
    fn state(&mut self) -> Result<UavState, U::Error> {
        let r = self.uav.state();
        self.note(UavCall::State(answer(&r, |s| s.into())));
        r
    }
    fn arm(&mut self) -> Result<(), U::Error> {
        let r = self.uav.arm();
        self.note(UavCall::Arm(answer(&r, |_| ())));
        r
    }
    fn request_offboard(&mut self) -> Result<(), U::Error> {
        let r = self.uav.request_offboard();
        self.note(UavCall::RequestOffboard(answer(&r, |_| ())));
        r
    }
    fn send_setpoint(&mut self, sp: &UavSetpoint) -> Result<(), U::Error> {
        let r = self.uav.send_setpoint(sp);
        self.note(UavCall::SendSetpoint(sp.into(), answer(&r, |_| ())));
        r
    }
    fn hold(&mut self) -> Result<(), U::Error> {
        let r = self.uav.hold();
        self.note(UavCall::Hold(answer(&r, |_| ())));
        r
    }
    fn land(&mut self) -> Result<(), U::Error> {
        let r = self.uav.land();
        self.note(UavCall::Land(answer(&r, |_| ())));
        r
    }
    fn last_refusal(&mut self) -> Option<String> {
        let r = self.uav.last_refusal();
        self.note(UavCall::LastRefusal(r.clone()));
        r
    }
    fn uplink_delay_s(&mut self) -> f64 {
        let r = self.uav.uplink_delay_s();
        self.note(UavCall::UplinkDelay(r));
        r
    }
}

/// A replayed call that found no recorded one like it.
#[derive(Debug, Clone, PartialEq)]
pub struct Unmatched {
    pub at: Timestamp,
    pub call: &'static str,
}

/// Answers a cycle's calls from its recorded ones (each call takes the
/// first recorded call of its kind left in the cycle) and keeps the
/// setpoints the replayed core sent.
#[derive(Debug, Default)]
pub struct ReplayUav {
    now: Timestamp,
    calls: VecDeque<UavCall>,
    /// The setpoints sent, with the cycle's time.
    pub sent: Vec<(Timestamp, SetpointRecord)>,
    /// Replayed calls the record did not have.
    pub unmatched: Vec<Unmatched>,
}

fn not_recorded() -> RecordedError {
    RecordedError {
        kind: hal::ErrorKind::Other,
        text: "replay: the record has no such call in this cycle".into(),
    }
}

fn replayed(a: &Answer<()>) -> Result<(), RecordedError> {
    a.clone().map_err(|e| RecordedError::from(&e))
}

impl ReplayUav {
    /// A new cycle at `now` with the calls recorded in it; the recorded
    /// calls the last cycle left unasked are returned.
    pub fn cycle(&mut self, now: Timestamp, calls: Vec<UavCall>) -> Vec<UavCall> {
        self.now = now;
        std::mem::replace(&mut self.calls, calls.into()).into()
    }

    fn take(&mut self, name: &'static str) -> Option<UavCall> {
        match self.calls.iter().position(|c| c.name() == name) {
            Some(i) => self.calls.remove(i),
            None => {
                self.unmatched.push(Unmatched {
                    at: self.now,
                    call: name,
                });
                None
            }
        }
    }

    fn unit(&mut self, name: &'static str) -> Result<(), RecordedError> {
        match self.take(name) {
            Some(
                UavCall::Arm(a)
                | UavCall::RequestOffboard(a)
                | UavCall::Hold(a)
                | UavCall::Land(a)
                | UavCall::SendSetpoint(_, a),
            ) => replayed(&a),
            _ => Err(not_recorded()),
        }
    }
}

impl ErrorType for ReplayUav {
    type Error = RecordedError;
}

impl Uav for ReplayUav {
    fn state(&mut self) -> Result<UavState, RecordedError> {
        match self.take("state") {
            Some(UavCall::State(a)) => a.as_ref().map(UavState::from).map_err(RecordedError::from),
            _ => Err(not_recorded()),
        }
    }
    fn arm(&mut self) -> Result<(), RecordedError> {
        self.unit("arm")
    }
    fn request_offboard(&mut self) -> Result<(), RecordedError> {
        self.unit("request_offboard")
    }
    fn send_setpoint(&mut self, sp: &UavSetpoint) -> Result<(), RecordedError> {
        self.sent.push((self.now, sp.into()));
        self.unit("send_setpoint")
    }
    fn hold(&mut self) -> Result<(), RecordedError> {
        self.unit("hold")
    }
    fn land(&mut self) -> Result<(), RecordedError> {
        self.unit("land")
    }
    fn last_refusal(&mut self) -> Option<String> {
        match self.take("last_refusal") {
            Some(UavCall::LastRefusal(r)) => r,
            _ => None,
        }
    }
    fn uplink_delay_s(&mut self) -> f64 {
        match self.take("uplink_delay_s") {
            Some(UavCall::UplinkDelay(d)) => d,
            _ => 0.0,
        }
    }
}
