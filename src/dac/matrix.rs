//! Row-major f32 matrices and the matrix product the learner is made of, on the gemm crate
//! (the kernel under candle's CPU matmul). Transposed operands are read in place through their
//! strides and products can accumulate into their destination, so a layer's forward and
//! backward passes allocate nothing beyond their results.

use gemm::Parallelism;

#[derive(Debug, Clone, PartialEq)]
pub struct Matrix {
    pub rows: usize,
    pub cols: usize,
    pub data: Vec<f32>,
}

/// A read-only operand: a matrix as it is or transposed.
#[derive(Clone, Copy)]
pub struct View<'a> {
    data: &'a [f32],
    rows: usize,
    cols: usize,
    row_stride: isize,
    col_stride: isize,
}

impl Matrix {
    pub fn zeros(rows: usize, cols: usize) -> Self {
        Self {
            rows,
            cols,
            data: vec![0.0; rows * cols],
        }
    }

    pub fn from_vec(rows: usize, cols: usize, data: Vec<f32>) -> Self {
        assert_eq!(
            data.len(),
            rows * cols,
            "a {rows}x{cols} matrix needs {} values",
            rows * cols
        );
        Self { rows, cols, data }
    }

    /// `rows` copies of this 1 x n row (a bias broadcast over a batch).
    pub fn repeat_row(&self, rows: usize) -> Self {
        debug_assert_eq!(self.rows, 1);
        Self {
            rows,
            cols: self.cols,
            data: self.data.repeat(rows),
        }
    }

    pub fn row(&self, i: usize) -> &[f32] {
        &self.data[i * self.cols..(i + 1) * self.cols]
    }

    pub fn view(&self) -> View<'_> {
        View {
            data: &self.data,
            rows: self.rows,
            cols: self.cols,
            row_stride: self.cols as isize,
            col_stride: 1,
        }
    }

    pub fn t(&self) -> View<'_> {
        View {
            data: &self.data,
            rows: self.cols,
            cols: self.rows,
            row_stride: 1,
            col_stride: self.cols as isize,
        }
    }

    /// Adds the column sums into `out` (1 x cols): a bias gradient. Sums run in f64: a bias
    /// gradient is a sum over the whole batch, often of terms that nearly cancel.
    pub fn add_column_sums_to(&self, out: &mut Matrix) {
        debug_assert_eq!(out.data.len(), self.cols);
        let mut sums = vec![0.0f64; self.cols];
        for row in self.data.chunks_exact(self.cols) {
            for (s, &x) in sums.iter_mut().zip(row) {
                *s += f64::from(x);
            }
        }
        for (o, s) in out.data.iter_mut().zip(sums) {
            *o = (f64::from(*o) + s) as f32;
        }
    }
}

impl View<'_> {
    pub fn t(self) -> Self {
        Self {
            rows: self.cols,
            cols: self.rows,
            row_stride: self.col_stride,
            col_stride: self.row_stride,
            ..self
        }
    }
}

/// `out = a b`, or `out += a b` when `accumulate`.
pub fn matmul_into(out: &mut Matrix, a: View, b: View, accumulate: bool) {
    assert!(
        a.cols == b.rows && out.rows == a.rows && out.cols == b.cols,
        "shapes {}x{} . {}x{} -> {}x{}",
        a.rows,
        a.cols,
        b.rows,
        b.cols,
        out.rows,
        out.cols
    );
    if out.data.is_empty() {
        return;
    }
    if a.cols == 0 {
        if !accumulate {
            out.data.fill(0.0);
        }
        return;
    }
    // SAFETY: the views and `out` are whole slices whose extents match the shapes and strides
    // checked above, and `out` is borrowed mutably, so it aliases neither operand.
    unsafe {
        gemm::gemm(
            a.rows,
            b.cols,
            a.cols,
            out.data.as_mut_ptr(),
            1,
            out.cols as isize,
            accumulate,
            a.data.as_ptr(),
            a.col_stride,
            a.row_stride,
            b.data.as_ptr(),
            b.col_stride,
            b.row_stride,
            1.0,
            1.0,
            false,
            false,
            false,
            // The update runs whole passes in parallel instead: gemm splitting products this
            // small cost more than it gained (2 threads: ~5 ms per update against ~6-7).
            Parallelism::None,
        );
    }
}

pub fn matmul(a: View, b: View) -> Matrix {
    let mut out = Matrix::zeros(a.rows, b.cols);
    matmul_into(&mut out, a, b, false);
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn naive(a: &[Vec<f32>], b: &[Vec<f32>]) -> Vec<f32> {
        let mut out = Vec::new();
        for row in a {
            for j in 0..b[0].len() {
                out.push(row.iter().zip(b).map(|(x, brow)| x * brow[j]).sum());
            }
        }
        out
    }

    fn rows_of(m: &Matrix) -> Vec<Vec<f32>> {
        m.data.chunks(m.cols).map(<[f32]>::to_vec).collect()
    }

    fn transpose(m: &Matrix) -> Matrix {
        let mut t = Matrix::zeros(m.cols, m.rows);
        for i in 0..m.rows {
            for j in 0..m.cols {
                t.data[j * m.rows + i] = m.data[i * m.cols + j];
            }
        }
        t
    }

    #[test]
    fn products_of_plain_and_transposed_operands_match_the_definition() {
        let a = Matrix::from_vec(3, 2, vec![1.0, 2.0, -1.0, 0.5, 3.0, -2.0]);
        let b = Matrix::from_vec(2, 4, vec![0.5, 1.0, -1.0, 2.0, 3.0, 0.0, 1.0, -0.5]);
        let want = naive(&rows_of(&a), &rows_of(&b));
        assert_eq!(matmul(a.view(), b.view()).data, want);
        let (at, bt) = (transpose(&a), transpose(&b));
        assert_eq!(matmul(at.t(), b.view()).data, want);
        assert_eq!(matmul(a.view(), bt.t()).data, want);
        assert_eq!(matmul(at.t(), bt.t()).data, want);

        let mut acc = Matrix::from_vec(3, 4, vec![1.0; 12]);
        matmul_into(&mut acc, a.view(), b.view(), true);
        assert_eq!(acc.data, want.iter().map(|x| x + 1.0).collect::<Vec<_>>());
        assert_eq!(matmul(at.view(), a.view()), matmul(a.view().t(), a.view()));
    }

    #[test]
    fn column_sums_and_repeated_rows() {
        let m = Matrix::from_vec(2, 3, vec![1.0, 2.0, 3.0, 10.0, 20.0, 30.0]);
        let mut sums = Matrix::from_vec(1, 3, vec![0.5, 0.0, 0.0]);
        m.add_column_sums_to(&mut sums);
        assert_eq!(sums.data, vec![11.5, 22.0, 33.0]);
        assert_eq!(
            sums.repeat_row(2).data,
            vec![11.5, 22.0, 33.0, 11.5, 22.0, 33.0]
        );
    }
}
