//! The solvers of the team QP, behind one small trait: [`split::SplitQp`]
//! (ours: the QP cut into independent optimal-control problems, each solved
//! by [`crate::ocp`]'s Riccati interior point) and [`clarabel::ClarabelQp`]
//! (the general sparse solver, kept to compare against).

pub mod clarabel;
pub mod export;
pub mod split;

use crate::qp::TickQp;

/// The solver's verdict on one QP.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SolveStatus {
    Solved,
    /// To reduced accuracy; usable.
    AlmostSolved,
    MaxIterations,
    NumericalError,
    /// The solver would not take this tick's data (logged).
    Refused,
    /// Another of the solver's own verdicts, by name.
    Other(&'static str),
}

impl SolveStatus {
    pub fn name(self) -> &'static str {
        match self {
            SolveStatus::Solved => "Solved",
            SolveStatus::AlmostSolved => "AlmostSolved",
            SolveStatus::MaxIterations => "MaxIterations",
            SolveStatus::NumericalError => "NumericalError",
            SolveStatus::Refused => "Refused",
            SolveStatus::Other(n) => n,
        }
    }
}

/// One solve: the verdict, the iterations, whether the answer may be used.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Solve {
    pub status: SolveStatus,
    pub iterations: u32,
    pub usable: bool,
}

/// How far a back-end solves.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Limits {
    pub tolerance: f64,
    pub max_iterations: u32,
    /// The least barrier a warm start keeps (ours only).
    pub warm_floor: f64,
}

impl Limits {
    pub fn from_config(cfg: &config::MpcConfig) -> Self {
        Limits {
            tolerance: cfg.solver_tolerance,
            max_iterations: cfg.solver_max_iterations,
            warm_floor: cfg.solver_warm_floor,
        }
    }
}

/// A solver of [`TickQp`]s, set up once for their structure.
pub trait QpBackend: Send {
    /// Solves the tick's QP; the answer is read with [`QpBackend::stage`].
    fn solve(&mut self, qp: &TickQp) -> Solve;

    /// Stage k of the latest answer in the model's indices: x_{k+1} and u_k
    /// (QP units), and the largest slack of the band's rows and of the
    /// other soft rows.
    fn stage(&self, k: usize, x: &mut [f64], u: &mut [f64]) -> [f64; 2];

    /// The latest QP in clarabel's sparse form, where this back-end builds it.
    fn snapshot(&self) -> Option<clarabel::QpSnapshot> {
        None
    }
}
