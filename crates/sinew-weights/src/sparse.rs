//! A small compressed-row sparse matrix used to assemble operators, plus the bridge to faer's
//! sparse Cholesky factorisation (the only place systems are solved).

use faer::linalg::solvers::Solve;
use faer::sparse::{SparseColMat, Triplet};
use faer::{Mat, Side};

use crate::WeightsError;

/// Square or rectangular sparse matrix in compressed-row form (sorted columns, no duplicates).
#[derive(Clone, Debug, PartialEq)]
pub struct CsrMatrix {
    /// Number of rows.
    pub rows: usize,
    /// Number of columns.
    pub cols: usize,
    /// Row start offsets into `col_idx`/`values` (`rows + 1` entries).
    pub row_ptr: Vec<usize>,
    /// Column index of each stored entry.
    pub col_idx: Vec<usize>,
    /// Value of each stored entry.
    pub values: Vec<f64>,
}

impl CsrMatrix {
    /// Builds a matrix from `(row, col, value)` triplets; duplicates are summed. The result is
    /// deterministic (entries are sorted before summation).
    pub fn from_triplets(rows: usize, cols: usize, mut t: Vec<(usize, usize, f64)>) -> Self {
        t.sort_by_key(|a| (a.0, a.1));
        let mut row_ptr = vec![0usize; rows + 1];
        let mut col_idx = Vec::with_capacity(t.len());
        let mut values: Vec<f64> = Vec::with_capacity(t.len());
        let mut last: Option<(usize, usize)> = None;
        for (r, c, v) in t {
            if last == Some((r, c)) {
                if let Some(x) = values.last_mut() {
                    *x += v;
                }
            } else {
                col_idx.push(c);
                values.push(v);
                row_ptr[r + 1] += 1;
                last = Some((r, c));
            }
        }
        for r in 0..rows {
            row_ptr[r + 1] += row_ptr[r];
        }
        Self {
            rows,
            cols,
            row_ptr,
            col_idx,
            values,
        }
    }

    /// Entries of row `r` as `(columns, values)`.
    pub fn row(&self, r: usize) -> (&[usize], &[f64]) {
        let (a, b) = (self.row_ptr[r], self.row_ptr[r + 1]);
        (&self.col_idx[a..b], &self.values[a..b])
    }

    /// Value at `(r, c)` (0 when not stored).
    pub fn get(&self, r: usize, c: usize) -> f64 {
        let (cols, vals) = self.row(r);
        match cols.binary_search(&c) {
            Ok(k) => vals[k],
            Err(_) => 0.0,
        }
    }

    /// `y = A x`.
    pub fn mul_vec(&self, x: &[f64], y: &mut [f64]) {
        for (r, yr) in y.iter_mut().enumerate().take(self.rows) {
            let (cols, vals) = self.row(r);
            *yr = cols.iter().zip(vals).map(|(&c, &v)| v * x[c]).sum();
        }
    }

    /// Number of stored entries.
    pub fn nnz(&self) -> usize {
        self.values.len()
    }

    /// Triplets of the stored entries, in row-major order.
    pub fn triplets(&self) -> impl Iterator<Item = (usize, usize, f64)> + '_ {
        (0..self.rows).flat_map(move |r| {
            let (cols, vals) = self.row(r);
            cols.iter().zip(vals).map(move |(&c, &v)| (r, c, v))
        })
    }

    /// Sub-matrix with the given rows and columns (`map_r[i]`/`map_c[j]` give the new index, or
    /// `usize::MAX` for dropped ones).
    pub fn select(
        &self,
        map_r: &[usize],
        new_rows: usize,
        map_c: &[usize],
        new_cols: usize,
    ) -> Self {
        let t = self
            .triplets()
            .filter_map(|(r, c, v)| {
                let (nr, nc) = (map_r[r], map_c[c]);
                (nr != usize::MAX && nc != usize::MAX).then_some((nr, nc, v))
            })
            .collect();
        Self::from_triplets(new_rows, new_cols, t)
    }
}

/// Sparse Cholesky factorisation (faer) of a symmetric positive definite matrix.
pub struct SpdFactor {
    llt: faer::sparse::linalg::solvers::Llt<usize, f64>,
    n: usize,
}

impl SpdFactor {
    /// Factorises `a` (symmetric; only its lower triangle is read).
    ///
    /// # Errors
    /// [`WeightsError::Factorization`] when `a` is not positive definite (for example a mesh
    /// component with no constrained vertex).
    pub fn new(a: &CsrMatrix, what: &'static str) -> Result<Self, WeightsError> {
        let t: Vec<Triplet<usize, usize, f64>> = a
            .triplets()
            .filter(|&(r, c, _)| r >= c)
            .map(|(r, c, v)| Triplet::new(r, c, v))
            .collect();
        let m =
            SparseColMat::<usize, f64>::try_new_from_triplets(a.rows, a.cols, &t).map_err(|e| {
                WeightsError::Factorization {
                    what,
                    detail: format!("{e:?}"),
                }
            })?;
        let llt = m
            .sp_cholesky(Side::Lower)
            .map_err(|e| WeightsError::Factorization {
                what,
                detail: format!("{e:?}"),
            })?;
        Ok(Self { llt, n: a.rows })
    }

    /// Solves `A X = B` for all columns of `b` (column-major, `n × cols`), in place.
    pub fn solve_columns(&self, b: &mut [f64], cols: usize) {
        let n = self.n;
        let mut m = Mat::<f64>::from_fn(n, cols, |i, j| b[j * n + i]);
        self.llt.solve_in_place(m.as_mut());
        for j in 0..cols {
            for i in 0..n {
                b[j * n + i] = m[(i, j)];
            }
        }
    }
}
