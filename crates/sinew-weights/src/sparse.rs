//! A small compressed-row sparse matrix used to assemble operators, plus the bridge to faer's
//! sparse Cholesky factorisation (the only place systems are solved).

use faer::dyn_stack::{MemBuffer, MemStack};
use faer::linalg::solvers::Solve;
use faer::sparse::linalg::amd;
use faer::sparse::linalg::cholesky::{
    LltRef, SymbolicCholesky, SymmetricOrdering, factorize_symbolic_cholesky,
};
use faer::sparse::{SparseColMat, SparseColMatRef, SymbolicSparseColMatRef, Triplet};
use faer::{Conj, Mat, MatMut, Par, Side};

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

/// The lower-triangle pattern of a symmetric matrix, symmetrically permuted by a fill-reducing
/// ordering, with its symbolic Cholesky analysis (elimination tree, supernodes). Any matrix with
/// the same pattern can be factorised numerically with [`SpdPattern::factor`] without redoing
/// the analysis, and the pattern of a principal sub-matrix is cut out directly
/// ([`SpdPattern::principal`]). Values are stored in the permuted order, so factorisations do
/// not permute. Everything here runs sequentially: callers that solve several systems
/// parallelise over the systems.
pub struct SpdPattern {
    n: usize,
    /// `fwd[new] = old`.
    fwd: Vec<usize>,
    /// `inv[old] = new`.
    inv: Vec<usize>,
    /// Permuted lower triangle: column starts and rows (sorted, diagonal first when stored).
    col_ptr: Vec<usize>,
    row_idx: Vec<usize>,
    /// Position in `row_idx` of each lower entry of the source matrix, in its row-major order
    /// (row `c`, columns `≥ c`).
    source: Vec<usize>,
    symbolic: SymbolicCholesky<usize>,
}

impl SpdPattern {
    /// Analyses the lower triangle of `a` (symmetric; its row `c` is its column `c`).
    /// `ordering`: a fill-reducing permutation to use (`ordering[new] = old`), or `None` for
    /// approximate minimum degree.
    ///
    /// # Errors
    /// [`WeightsError::Factorization`] when `a` is not square, `ordering` is not a permutation
    /// of `0..n`, or memory runs out.
    pub fn new(
        a: &CsrMatrix,
        ordering: Option<&[usize]>,
        what: &'static str,
    ) -> Result<Self, WeightsError> {
        let err = |detail: String| WeightsError::Factorization { what, detail };
        if a.rows != a.cols {
            return Err(err(format!("not square ({} × {})", a.rows, a.cols)));
        }
        let n = a.rows;
        let lower = |c: usize| {
            let (cols, _) = a.row(c);
            cols.iter().copied().filter(move |&r| r >= c && r < n)
        };
        let (fwd, inv) = match ordering {
            Some(fwd) => {
                if fwd.len() != n {
                    return Err(err(format!("ordering of length {} for {n}", fwd.len())));
                }
                let mut inv = vec![usize::MAX; n];
                for (new, &old) in fwd.iter().enumerate() {
                    if old >= n || inv[old] != usize::MAX {
                        return Err(err("ordering is not a permutation".into()));
                    }
                    inv[old] = new;
                }
                (fwd.to_vec(), inv)
            }
            None => {
                let mut col_ptr = Vec::with_capacity(n + 1);
                let mut row_idx = Vec::new();
                col_ptr.push(0);
                for c in 0..n {
                    row_idx.extend(lower(c));
                    col_ptr.push(row_idx.len());
                }
                let pattern = SymbolicSparseColMatRef::new_checked(n, n, &col_ptr, None, &row_idx);
                let (mut fwd, mut inv) = (vec![0usize; n], vec![0usize; n]);
                let mut mem = MemBuffer::try_new(amd::order_scratch::<usize>(n, row_idx.len()))
                    .map_err(|e| err(format!("{e:?}")))?;
                amd::order(
                    &mut fwd,
                    &mut inv,
                    pattern,
                    amd::Control::default(),
                    MemStack::new(&mut mem),
                )
                .map_err(|e| err(format!("{e:?}")))?;
                (fwd, inv)
            }
        };
        // Permuted lower triangle: entry (r, c) goes to (max, min) of (inv[r], inv[c]).
        let mut counts = vec![0usize; n + 1];
        let mut entries = Vec::with_capacity(a.nnz() / 2 + n);
        for c in 0..n {
            for r in lower(c) {
                let (pr, pc) = (inv[r], inv[c]);
                let (row, col) = (pr.max(pc), pr.min(pc));
                counts[col + 1] += 1;
                entries.push((row, col));
            }
        }
        for c in 0..n {
            counts[c + 1] += counts[c];
        }
        let col_ptr = counts.clone();
        let mut next = counts;
        let mut row_idx = vec![0usize; entries.len()];
        let mut slot = vec![0usize; entries.len()];
        for (k, &(row, col)) in entries.iter().enumerate() {
            slot[k] = next[col];
            row_idx[next[col]] = row;
            next[col] += 1;
        }
        // Sort the rows of each column, carrying the source positions along.
        let mut order: Vec<usize> = (0..row_idx.len()).collect();
        for c in 0..n {
            order[col_ptr[c]..col_ptr[c + 1]].sort_unstable_by_key(|&k| row_idx[k]);
        }
        let mut position = vec![0usize; row_idx.len()];
        for (new_pos, &old_pos) in order.iter().enumerate() {
            position[old_pos] = new_pos;
        }
        let row_idx: Vec<usize> = order.iter().map(|&k| row_idx[k]).collect();
        let source = slot.iter().map(|&s| position[s]).collect();
        Self::with_pattern(n, fwd, inv, col_ptr, row_idx, source, what)
    }

    fn with_pattern(
        n: usize,
        fwd: Vec<usize>,
        inv: Vec<usize>,
        col_ptr: Vec<usize>,
        row_idx: Vec<usize>,
        source: Vec<usize>,
        what: &'static str,
    ) -> Result<Self, WeightsError> {
        // Without a permutation faer's symbolic analysis reads the matrix as an upper triangle
        // whatever the side, so hand it the transposed (upper) pattern.
        let mut up_ptr = vec![0usize; n + 1];
        for &r in &row_idx {
            up_ptr[r + 1] += 1;
        }
        for c in 0..n {
            up_ptr[c + 1] += up_ptr[c];
        }
        let mut next = up_ptr.clone();
        let mut up_idx = vec![0usize; row_idx.len()];
        for c in 0..n {
            for &r in &row_idx[col_ptr[c]..col_ptr[c + 1]] {
                up_idx[next[r]] = c;
                next[r] += 1;
            }
        }
        let upper = SymbolicSparseColMatRef::new_checked(n, n, &up_ptr, None, &up_idx);
        let symbolic = factorize_symbolic_cholesky(
            upper,
            Side::Upper,
            SymmetricOrdering::Identity,
            Default::default(),
        )
        .map_err(|e| WeightsError::Factorization {
            what,
            detail: format!("{e:?}"),
        })?;
        Ok(Self {
            n,
            fwd,
            inv,
            col_ptr,
            row_idx,
            source,
            symbolic,
        })
    }

    /// Dimension.
    pub fn n(&self) -> usize {
        self.n
    }

    /// Stored entries of the Cholesky factor.
    pub fn len_val(&self) -> usize {
        self.symbolic.len_val()
    }

    /// The fill-reducing ordering in use (`[new] = old`).
    pub fn ordering(&self) -> &[usize] {
        &self.fwd
    }

    /// Position of the diagonal entry of each (original) row among the stored values, if all
    /// diagonal entries are stored.
    pub fn diagonal_positions(&self) -> Option<Vec<usize>> {
        (0..self.n)
            .map(|i| {
                let c = self.inv[i];
                let k = self.col_ptr[c];
                (k < self.col_ptr[c + 1] && self.row_idx[k] == c).then_some(k)
            })
            .collect()
    }

    /// Values of `a`'s lower triangle in this pattern's (permuted) order. `a` must have the
    /// pattern this was built from; if its lower triangle has a different number of entries,
    /// entries are looked up one by one (missing ones read as 0).
    pub fn lower_values(&self, a: &CsrMatrix) -> Vec<f64> {
        let mut v = vec![0.0; self.row_idx.len()];
        let n = self.n.min(a.rows);
        let lower = (0..n).flat_map(|c| {
            let (cols, vals) = a.row(c);
            cols.iter()
                .zip(vals)
                .filter(move |&(&r, _)| r >= c && r < self.n)
                .map(|(_, &x)| x)
        });
        if lower.clone().count() == self.source.len() {
            for (x, &k) in lower.zip(&self.source) {
                v[k] = x;
            }
        } else {
            for c in 0..self.n {
                for k in self.col_ptr[c]..self.col_ptr[c + 1] {
                    let (r, cc) = (self.fwd[self.row_idx[k]], self.fwd[c]);
                    if r < a.rows && cc < a.cols {
                        v[k] = a.get(r, cc);
                    }
                }
            }
        }
        v
    }

    /// The principal sub-matrix of the unknowns with `keep[i]`, with `values` (in this
    /// pattern's order) cut down to it. Its unknowns are the kept ones in increasing order
    /// (returned), ordered by the restriction of this ordering.
    ///
    /// # Errors
    /// As [`SpdPattern::new`].
    pub fn principal(
        &self,
        values: &[f64],
        keep: &[bool],
        what: &'static str,
    ) -> Result<(Self, Vec<f64>, Vec<usize>), WeightsError> {
        let kept: Vec<usize> = (0..self.n)
            .filter(|&i| keep.get(i) == Some(&true))
            .collect();
        let mut sub_of = vec![usize::MAX; self.n];
        for (k, &i) in kept.iter().enumerate() {
            sub_of[i] = k;
        }
        // New (permuted) index of the sub-matrix for each kept permuted index.
        let mut new_of = vec![usize::MAX; self.n];
        let mut fwd = Vec::with_capacity(kept.len());
        for (p, &old) in self.fwd.iter().enumerate() {
            if sub_of[old] != usize::MAX {
                new_of[p] = fwd.len();
                fwd.push(sub_of[old]);
            }
        }
        let mut inv = vec![0usize; kept.len()];
        for (new, &old) in fwd.iter().enumerate() {
            inv[old] = new;
        }
        let mut col_ptr = Vec::with_capacity(kept.len() + 1);
        let mut row_idx = Vec::new();
        let mut sub_values = Vec::new();
        col_ptr.push(0);
        for c in 0..self.n {
            if new_of[c] == usize::MAX {
                continue;
            }
            for k in self.col_ptr[c]..self.col_ptr[c + 1] {
                let r = new_of[self.row_idx[k]];
                if r != usize::MAX {
                    row_idx.push(r);
                    sub_values.push(values.get(k).copied().unwrap_or(0.0));
                }
            }
            col_ptr.push(row_idx.len());
        }
        let source = (0..row_idx.len()).collect();
        let sub = Self::with_pattern(kept.len(), fwd, inv, col_ptr, row_idx, source, what)?;
        Ok((sub, sub_values, kept))
    }

    /// Numeric factorisation of the matrix with this pattern and lower-triangle `values`
    /// (in this pattern's order, see [`SpdPattern::lower_values`]).
    ///
    /// # Errors
    /// [`WeightsError::Factorization`] when the matrix is not numerically positive definite or
    /// `values` has the wrong length.
    pub fn factor(
        &self,
        values: &[f64],
        what: &'static str,
    ) -> Result<SpdNumeric<'_>, WeightsError> {
        let err = |detail: String| WeightsError::Factorization { what, detail };
        if values.len() != self.row_idx.len() {
            return Err(err(format!(
                "{} values for {} pattern entries",
                values.len(),
                self.row_idx.len()
            )));
        }
        let a = SparseColMatRef::new(
            SymbolicSparseColMatRef::new_checked(
                self.n,
                self.n,
                &self.col_ptr,
                None,
                &self.row_idx,
            ),
            values,
        );
        let mut l = vec![0.0; self.symbolic.len_val()];
        let mut mem = MemBuffer::try_new(
            self.symbolic
                .factorize_numeric_llt_scratch::<f64>(Par::Seq, Default::default()),
        )
        .map_err(|e| err(format!("{e:?}")))?;
        self.symbolic
            .factorize_numeric_llt(
                &mut l,
                a,
                Side::Lower,
                Default::default(),
                Par::Seq,
                MemStack::new(&mut mem),
                Default::default(),
            )
            .map_err(|e| err(format!("{e:?}")))?;
        Ok(SpdNumeric { pattern: self, l })
    }
}

/// A numeric Cholesky factor over an [`SpdPattern`].
pub struct SpdNumeric<'a> {
    pattern: &'a SpdPattern,
    l: Vec<f64>,
}

impl SpdNumeric<'_> {
    /// Solves `A X = B` for all columns of `b` (column-major, `n × cols`, original order), in
    /// place, sequentially.
    pub fn solve_columns(&self, b: &mut [f64], cols: usize) {
        let p = self.pattern;
        let n = p.n;
        if n == 0 || cols == 0 {
            return;
        }
        let mut x = vec![0.0; n * cols];
        for j in 0..cols {
            for (i, &old) in p.fwd.iter().enumerate() {
                x[j * n + i] = b[j * n + old];
            }
        }
        let mut mem = MemBuffer::new(p.symbolic.solve_in_place_scratch::<f64>(cols, Par::Seq));
        LltRef::new(&p.symbolic, &self.l).solve_in_place_with_conj(
            Conj::No,
            MatMut::from_column_major_slice_mut(&mut x, n, cols),
            Par::Seq,
            MemStack::new(&mut mem),
        );
        for j in 0..cols {
            for (i, &old) in p.fwd.iter().enumerate() {
                b[j * n + old] = x[j * n + i];
            }
        }
    }
}
