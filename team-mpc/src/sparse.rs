//! A sparse matrix assembled in a fixed order, so that each tick writes new
//! values into the same pattern (what clarabel's in-place updates need).

use clarabel::algebra::CscMatrix;

/// Assembles triplets. The first pass fixes the pattern; later passes must
/// push the same (row, col) sequence and only change values.
#[derive(Debug, Clone)]
pub struct Assembler {
    rows: usize,
    cols: usize,
    pattern: Vec<(usize, usize)>,
    values: Vec<f64>,
    cursor: usize,
    /// Triplet index -> position in the CSC value array.
    map: Vec<usize>,
    frozen: bool,
    /// Set when a later pass strayed from the pattern (a bug, reported not panicked).
    pub mismatch: bool,
}

impl Assembler {
    pub fn new(rows: usize, cols: usize) -> Self {
        Assembler {
            rows,
            cols,
            pattern: Vec::new(),
            values: Vec::new(),
            cursor: 0,
            map: Vec::new(),
            frozen: false,
            mismatch: false,
        }
    }

    /// Starts a pass that rewrites the values.
    pub fn begin(&mut self) {
        self.cursor = 0;
        for v in &mut self.values {
            *v = 0.0;
        }
    }

    pub fn push(&mut self, r: usize, c: usize, v: f64) {
        if self.frozen {
            match self.pattern.get(self.cursor) {
                Some(&(pr, pc)) if pr == r && pc == c => self.values[self.cursor] = v,
                _ => self.mismatch = true,
            }
        } else {
            self.pattern.push((r, c));
            self.values.push(v);
        }
        self.cursor += 1;
    }

    /// Builds the CSC matrix and freezes the pattern.
    pub fn build(&mut self) -> CscMatrix<f64> {
        let mut order: Vec<usize> = (0..self.pattern.len()).collect();
        order.sort_by_key(|&k| (self.pattern[k].1, self.pattern[k].0));
        let mut colptr = vec![0; self.cols + 1];
        let mut rowval = Vec::with_capacity(order.len());
        let mut nzval = Vec::with_capacity(order.len());
        self.map = vec![0; self.pattern.len()];
        let mut last: Option<(usize, usize)> = None;
        for &k in &order {
            let (r, c) = self.pattern[k];
            if last != Some((r, c)) {
                rowval.push(r);
                nzval.push(0.0);
                colptr[c + 1] += 1;
                last = Some((r, c));
            }
            let pos = nzval.len() - 1;
            nzval[pos] += self.values[k];
            self.map[k] = pos;
        }
        for c in 0..self.cols {
            colptr[c + 1] += colptr[c];
        }
        self.frozen = true;
        CscMatrix::new(self.rows, self.cols, colptr, rowval, nzval)
    }

    /// Writes this pass's values into `nzval` (the CSC values of [`Assembler::build`]).
    pub fn scatter(&self, nzval: &mut [f64]) {
        for v in nzval.iter_mut() {
            *v = 0.0;
        }
        for (k, &pos) in self.map.iter().enumerate() {
            if let (Some(slot), Some(v)) = (nzval.get_mut(pos), self.values.get(k)) {
                *slot += *v;
            }
        }
    }

    pub fn complete(&self) -> bool {
        !self.mismatch && self.cursor == self.pattern.len()
    }
}
