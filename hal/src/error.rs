//! Errors the mission can act on without knowing the device behind them
//! (the embedded-hal pattern: a concrete error per implementation, a shared kind).

use core::fmt;

/// What went wrong, in terms a caller can react to.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[non_exhaustive]
pub enum ErrorKind {
    /// No answer in time (a command acknowledgement, a first reading).
    Timeout,
    /// The link to the device is gone (heartbeat lost, topic silent, port closed).
    LinkLost,
    /// The device refused the request (denied command, wrong mode).
    Rejected,
    /// A value outside what the device accepts (thrust over its limit, NaN).
    OutOfRange,
    /// The device is not ready yet (no fix, not armed, still starting).
    NotReady,
    /// Data arrived but could not be used (malformed, wrong frame, non-finite).
    InvalidData,
    /// The device has been released and must not be commanded (failsafe, pilot took over).
    Released,
    /// Anything else; the implementation's own error says more.
    Other,
}

impl fmt::Display for ErrorKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let s = match self {
            ErrorKind::Timeout => "timeout",
            ErrorKind::LinkLost => "link lost",
            ErrorKind::Rejected => "rejected",
            ErrorKind::OutOfRange => "out of range",
            ErrorKind::NotReady => "not ready",
            ErrorKind::InvalidData => "invalid data",
            ErrorKind::Released => "released",
            ErrorKind::Other => "other",
        };
        f.write_str(s)
    }
}

impl core::str::FromStr for ErrorKind {
    type Err = ();

    /// The inverse of `Display` (a record's error read back).
    fn from_str(s: &str) -> Result<Self, ()> {
        use ErrorKind::*;
        [
            Timeout,
            LinkLost,
            Rejected,
            OutOfRange,
            NotReady,
            InvalidData,
            Released,
            Other,
        ]
        .into_iter()
        .find(|k| k.to_string() == s)
        .ok_or(())
    }
}

/// A device error: anything printable with a [`ErrorKind`].
pub trait Error: fmt::Debug + fmt::Display {
    fn kind(&self) -> ErrorKind;
}

impl Error for ErrorKind {
    fn kind(&self) -> ErrorKind {
        *self
    }
}

/// Supertrait of every device trait: names its error type once.
pub trait ErrorType {
    type Error: Error;
}

impl<T: ErrorType + ?Sized> ErrorType for &mut T {
    type Error = T::Error;
}
