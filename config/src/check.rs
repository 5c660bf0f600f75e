//! Range checks that collect every problem with the field's dotted path.

use core::fmt;

/// One field outside what is allowed.
#[derive(Debug, Clone, PartialEq)]
pub struct FieldProblem {
    /// Dotted path, as written in the TOML file (`usv.mass_kg`).
    pub field: String,
    pub value: String,
    pub allowed: String,
}

impl fmt::Display for FieldProblem {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "`{}` = {} is not allowed: must be {}",
            self.field, self.value, self.allowed
        )
    }
}

/// Collects problems under a path prefix.
#[derive(Debug, Default)]
pub struct Checker {
    prefix: Vec<&'static str>,
    pub problems: Vec<FieldProblem>,
}

impl Checker {
    /// Runs `f` with `name` pushed onto the path.
    pub fn section(&mut self, name: &'static str, f: impl FnOnce(&mut Checker)) {
        self.prefix.push(name);
        f(self);
        self.prefix.pop();
    }

    fn path(&self, field: &str) -> String {
        let mut p = self.prefix.join(".");
        if !p.is_empty() {
            p.push('.');
        }
        p.push_str(field);
        p
    }

    fn push(&mut self, field: &str, value: f64, allowed: String) {
        let field = self.path(field);
        self.problems.push(FieldProblem {
            field,
            value: format!("{value}"),
            allowed,
        });
    }

    /// Finite and strictly positive.
    pub fn positive(&mut self, field: &str, v: f64) {
        if !(v.is_finite() && v > 0.0) {
            self.push(field, v, "a finite number > 0".into());
        }
    }

    /// Finite and >= 0.
    pub fn non_negative(&mut self, field: &str, v: f64) {
        if !(v.is_finite() && v >= 0.0) {
            self.push(field, v, "a finite number >= 0".into());
        }
    }

    /// Finite, any sign.
    pub fn finite(&mut self, field: &str, v: f64) {
        if !v.is_finite() {
            self.push(field, v, "a finite number".into());
        }
    }

    /// Finite and within [lo, hi].
    pub fn between(&mut self, field: &str, v: f64, lo: f64, hi: f64) {
        if !(v.is_finite() && v >= lo && v <= hi) {
            self.push(field, v, format!("in [{lo}, {hi}]"));
        }
    }

    /// A condition involving several fields; `allowed` says what must hold.
    pub fn require(&mut self, ok: bool, field: &str, v: f64, allowed: &str) {
        if !ok {
            self.push(field, v, allowed.into());
        }
    }
}
