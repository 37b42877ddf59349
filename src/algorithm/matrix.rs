//! Row-major f32 matrices and the matrix product the learner is made of, on the gemm crate
//! (the kernel under candle's CPU matmul). Transposed operands are read in place through their
//! strides and products can accumulate into their destination, so a layer's forward and
//! backward passes allocate nothing beyond their results.
//!
//! Soundness: gemm reads and writes through raw pointers with the sizes and strides it is
//! given. The fields here are private, so every [`Matrix`] keeps `data.len() == rows * cols`
//! (checked by its constructors) and every [`View`] covers its elements; [`matmul_into`] checks
//! the shapes and extents again, with `assert!`, before it hands them to gemm.

use gemm::Parallelism;

/// A `rows` x `cols` matrix, row-major.
///
/// Invariant: `data.len() == rows * cols`, and that product does not overflow.
#[derive(Debug, Clone, PartialEq)]
pub struct Matrix {
    rows: usize,
    cols: usize,
    data: Vec<f32>,
}

/// A read-only operand: a matrix as it is or transposed. Element `(i, j)` is
/// `data[i * row_stride + j * col_stride]`.
///
/// Built only from a [`Matrix`] (fields private), so those indices lie within `data`;
/// [`View::extent_checked`] checks it again before a product uses the strides.
#[derive(Clone, Copy)]
pub struct View<'a> {
    data: &'a [f32],
    rows: usize,
    cols: usize,
    row_stride: usize,
    col_stride: usize,
}

/// `rows * cols`, or a panic where it overflows.
fn checked_len(rows: usize, cols: usize) -> usize {
    rows.checked_mul(cols)
        .unwrap_or_else(|| panic!("a {rows}x{cols} matrix has more values than a usize counts"))
}

impl Matrix {
    pub fn zeros(rows: usize, cols: usize) -> Self {
        Self {
            rows,
            cols,
            data: vec![0.0; checked_len(rows, cols)],
        }
    }

    /// A `rows` x `cols` matrix of row-major `data`; panics unless `data` has `rows * cols`
    /// values.
    pub fn from_vec(rows: usize, cols: usize, data: Vec<f32>) -> Self {
        let len = checked_len(rows, cols);
        assert_eq!(
            data.len(),
            len,
            "a {rows}x{cols} matrix needs {len} values, got {}",
            data.len()
        );
        Self { rows, cols, data }
    }

    #[inline]
    pub fn rows(&self) -> usize {
        self.rows
    }

    #[inline]
    pub fn cols(&self) -> usize {
        self.cols
    }

    /// The values, row-major (`rows * cols` of them).
    #[inline]
    pub fn data(&self) -> &[f32] {
        &self.data
    }

    /// The values, row-major, to change in place (a slice: the length stays `rows * cols`).
    #[inline]
    pub fn data_mut(&mut self) -> &mut [f32] {
        &mut self.data
    }

    /// The values, row-major.
    #[inline]
    pub fn into_data(self) -> Vec<f32> {
        self.data
    }

    /// `rows` copies of this 1 x n row (a bias broadcast over a batch).
    pub fn repeat_row(&self, rows: usize) -> Self {
        assert_eq!(self.rows, 1, "repeat_row takes a 1 x n matrix");
        Self::from_vec(rows, self.cols, self.data.repeat(rows))
    }

    pub fn row(&self, i: usize) -> &[f32] {
        &self.data[i * self.cols..(i + 1) * self.cols]
    }

    pub fn view(&self) -> View<'_> {
        View {
            data: &self.data,
            rows: self.rows,
            cols: self.cols,
            row_stride: self.cols,
            col_stride: 1,
        }
    }

    pub fn t(&self) -> View<'_> {
        View {
            data: &self.data,
            rows: self.cols,
            cols: self.rows,
            row_stride: 1,
            col_stride: self.cols,
        }
    }

    /// Adds the column sums into `out` (1 x cols): a bias gradient. Sums run in f64: a bias
    /// gradient is a sum over the whole batch, often of terms that nearly cancel.
    pub fn add_column_sums_to(&self, out: &mut Matrix) {
        assert!(
            out.rows == 1 && out.cols == self.cols,
            "column sums of a {}x{} matrix go into a 1x{}, not a {}x{}",
            self.rows,
            self.cols,
            self.cols,
            out.rows,
            out.cols
        );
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

    #[inline]
    pub fn rows(&self) -> usize {
        self.rows
    }

    #[inline]
    pub fn cols(&self) -> usize {
        self.cols
    }

    /// The strides as gemm takes them, `(row_stride, col_stride)`, after checking that a
    /// non-empty view's last element, `(rows - 1) * row_stride + (cols - 1) * col_stride`,
    /// lies within `data` and that both strides fit an `isize`.
    fn extent_checked(&self, name: &str) -> (isize, isize) {
        assert!(self.rows > 0 && self.cols > 0, "{name} is empty");
        let last = (self.rows - 1)
            .checked_mul(self.row_stride)
            .zip((self.cols - 1).checked_mul(self.col_stride))
            .and_then(|(r, c)| r.checked_add(c));
        assert!(
            last.is_some_and(|last| last < self.data.len()),
            "{name}: a {}x{} view with strides ({}, {}) reaches past its {} values",
            self.rows,
            self.cols,
            self.row_stride,
            self.col_stride,
            self.data.len()
        );
        let stride = |s: usize| {
            isize::try_from(s).unwrap_or_else(|_| panic!("{name}: stride {s} exceeds isize"))
        };
        (stride(self.row_stride), stride(self.col_stride))
    }
}

/// `out = a b`, or `out += a b` when `accumulate`. Panics unless `a` is m x k, `b` k x n and
/// `out` m x n.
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
    // From here m = a.rows, n = b.cols and k = a.cols are all at least 1.
    let (a_row_stride, a_col_stride) = a.extent_checked("left operand");
    let (b_row_stride, b_col_stride) = b.extent_checked("right operand");
    // `out` is row-major m x n: strides (n, 1), last element (m - 1) n + n - 1 = m n - 1.
    assert_eq!(
        out.data.len(),
        checked_len(out.rows, out.cols),
        "a matrix keeps rows * cols values"
    );
    let out_row_stride = isize::try_from(out.cols).expect("a matrix row fits an isize");
    // SAFETY: gemm reads lhs elements (i, p) at `a.data[i * a_row_stride + p * a_col_stride]`
    // for i < m = a.rows, p < k = a.cols, rhs elements (p, j) at
    // `b.data[p * b_row_stride + j * b_col_stride]` for p < k = b.rows, j < n = b.cols, and
    // writes (and, when `accumulate`, reads) dst elements (i, j) at
    // `out.data[i * out.cols + j]`. The asserts above check that k agrees (a.cols == b.rows),
    // that `out` is m x n, that each operand's last element lies within its slice (so every
    // element does: the strides are non-negative) and that `out.data` holds exactly m n values;
    // the strides fit an isize, so gemm's pointer offsets stay within those allocations.
    // Distinct dst indices are distinct elements (strides n >= 1 and 1). `out` is borrowed
    // mutably while `a` and `b` are shared borrows, so dst aliases neither operand.
    unsafe {
        gemm::gemm(
            a.rows,
            b.cols,
            a.cols,
            out.data.as_mut_ptr(),
            1,
            out_row_stride,
            accumulate,
            a.data.as_ptr(),
            a_col_stride,
            a_row_stride,
            b.data.as_ptr(),
            b_col_stride,
            b_row_stride,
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

/// `a b`; panics unless `a` is m x k and `b` k x n.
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
        m.data().chunks(m.cols()).map(<[f32]>::to_vec).collect()
    }

    fn transpose(m: &Matrix) -> Matrix {
        let mut t = Matrix::zeros(m.cols(), m.rows());
        for i in 0..m.rows() {
            for j in 0..m.cols() {
                t.data_mut()[j * m.rows() + i] = m.data()[i * m.cols() + j];
            }
        }
        t
    }

    /// The definition, one sum per element: out(i, j) = init(i, j) + sum_p a(i, p) b(p, j).
    fn triple_loop(a: &Matrix, b: &Matrix, init: &Matrix) -> Matrix {
        let (m, k, n) = (a.rows(), a.cols(), b.cols());
        let mut out = init.clone();
        for i in 0..m {
            for j in 0..n {
                let mut sum = 0.0;
                for p in 0..k {
                    sum += a.data()[i * k + p] * b.data()[p * n + j];
                }
                out.data_mut()[i * n + j] += sum;
            }
        }
        out
    }

    /// Small integers, so that every sum is exact whatever order gemm adds in.
    fn integers(rows: usize, cols: usize, seed: usize) -> Matrix {
        let data = (0..rows * cols)
            .map(|i| ((i * 7 + seed * 13) % 11) as f32 - 5.0)
            .collect();
        Matrix::from_vec(rows, cols, data)
    }

    #[test]
    fn products_of_plain_and_transposed_operands_match_the_definition() {
        let a = Matrix::from_vec(3, 2, vec![1.0, 2.0, -1.0, 0.5, 3.0, -2.0]);
        let b = Matrix::from_vec(2, 4, vec![0.5, 1.0, -1.0, 2.0, 3.0, 0.0, 1.0, -0.5]);
        let want = naive(&rows_of(&a), &rows_of(&b));
        assert_eq!(matmul(a.view(), b.view()).data(), want);
        let (at, bt) = (transpose(&a), transpose(&b));
        assert_eq!(matmul(at.t(), b.view()).data(), want);
        assert_eq!(matmul(a.view(), bt.t()).data(), want);
        assert_eq!(matmul(at.t(), bt.t()).data(), want);

        let mut acc = Matrix::from_vec(3, 4, vec![1.0; 12]);
        matmul_into(&mut acc, a.view(), b.view(), true);
        assert_eq!(acc.data(), want.iter().map(|x| x + 1.0).collect::<Vec<_>>());
        assert_eq!(matmul(at.view(), a.view()), matmul(a.view().t(), a.view()));
    }

    #[test]
    fn products_match_a_triple_loop_on_many_shapes() {
        for (m, k, n) in [
            (1, 1, 1),
            (3, 2, 4),
            (5, 7, 3),
            (17, 33, 9),
            (64, 5, 1),
            (1, 40, 70),
            (256, 27, 64),
        ] {
            let (a, b) = (integers(m, k, 1), integers(k, n, 2));
            let (at, bt) = (transpose(&a), transpose(&b));
            let want = triple_loop(&a, &b, &Matrix::zeros(m, n));
            let shape = format!("{m}x{k} . {k}x{n}");
            assert_eq!(matmul(a.view(), b.view()), want, "{shape}");
            assert_eq!(matmul(at.t(), b.view()), want, "{shape}, a transposed");
            assert_eq!(matmul(a.view(), bt.t()), want, "{shape}, b transposed");
            assert_eq!(matmul(at.t(), bt.t()), want, "{shape}, both transposed");
            assert_eq!(
                matmul(bt.view(), at.view()),
                transpose(&want),
                "{shape}, (ab)^T"
            );

            let init = integers(m, n, 3);
            let want = triple_loop(&a, &b, &init);
            for (lhs, rhs) in [(a.view(), b.view()), (at.t(), bt.t())] {
                let mut acc = init.clone();
                matmul_into(&mut acc, lhs, rhs, true);
                assert_eq!(acc, want, "{shape}, accumulated");
                let mut over = init.clone();
                matmul_into(&mut over, lhs, rhs, false);
                assert_eq!(over, matmul(a.view(), b.view()), "{shape}, overwritten");
            }
        }
    }

    #[test]
    fn empty_products() {
        let (a, b) = (Matrix::zeros(2, 0), Matrix::zeros(0, 3));
        assert_eq!(matmul(a.view(), b.view()), Matrix::zeros(2, 3));
        let mut acc = Matrix::from_vec(2, 3, vec![1.0; 6]);
        matmul_into(&mut acc, a.view(), b.view(), true);
        assert_eq!(acc.data(), [1.0; 6]);
        matmul_into(&mut acc, a.view(), b.view(), false);
        assert_eq!(acc.data(), [0.0; 6]);
        assert_eq!(
            matmul(Matrix::zeros(0, 4).view(), integers(4, 2, 0).view()),
            Matrix::zeros(0, 2)
        );
        assert_eq!(
            matmul(integers(3, 4, 0).view(), Matrix::zeros(4, 0).view()),
            Matrix::zeros(3, 0)
        );
    }

    #[test]
    fn accessors() {
        let mut m = Matrix::from_vec(2, 3, vec![1.0, 2.0, 3.0, 4.0, 5.0, 6.0]);
        assert_eq!((m.rows(), m.cols()), (2, 3));
        assert_eq!(m.row(1), [4.0, 5.0, 6.0]);
        m.data_mut()[0] = -1.0;
        assert_eq!((m.view().rows(), m.view().cols()), (2, 3));
        assert_eq!((m.t().rows(), m.t().cols()), (3, 2));
        assert_eq!(m.into_data(), vec![-1.0, 2.0, 3.0, 4.0, 5.0, 6.0]);
    }

    #[test]
    #[should_panic(expected = "a 2x3 matrix needs 6 values, got 5")]
    fn from_vec_refuses_too_few_values() {
        Matrix::from_vec(2, 3, vec![0.0; 5]);
    }

    #[test]
    #[should_panic(expected = "a 2x3 matrix needs 6 values, got 7")]
    fn from_vec_refuses_too_many_values() {
        Matrix::from_vec(2, 3, vec![0.0; 7]);
    }

    #[test]
    #[should_panic(expected = "more values than a usize counts")]
    fn from_vec_refuses_a_size_that_overflows() {
        // rows * cols wraps to 0 on 64 bits: an empty vector must not pass for it.
        Matrix::from_vec(1 << 32, 1 << 32, Vec::new());
    }

    #[test]
    #[should_panic(expected = "more values than a usize counts")]
    fn zeros_refuses_a_size_that_overflows() {
        Matrix::zeros(usize::MAX, 2);
    }

    #[test]
    #[should_panic(expected = "shapes 2x3 . 2x4 -> 2x4")]
    fn product_refuses_mismatched_inner_sizes() {
        matmul(Matrix::zeros(2, 3).view(), Matrix::zeros(2, 4).view());
    }

    #[test]
    #[should_panic(expected = "shapes 3x2 . 3x4 -> 3x4")]
    fn product_refuses_mismatched_transposed_operands() {
        // a.t() is 3x2, b is 3x4.
        matmul(Matrix::zeros(2, 3).t(), Matrix::zeros(3, 4).view());
    }

    #[test]
    #[should_panic(expected = "shapes 2x3 . 3x4 -> 2x5")]
    fn product_refuses_a_destination_of_the_wrong_shape() {
        let mut out = Matrix::zeros(2, 5);
        matmul_into(
            &mut out,
            Matrix::zeros(2, 3).view(),
            Matrix::zeros(3, 4).view(),
            true,
        );
    }

    #[test]
    #[should_panic(expected = "shapes 2x3 . 3x4 -> 4x2")]
    fn product_refuses_a_transposed_destination_shape() {
        let mut out = Matrix::zeros(4, 2);
        matmul_into(
            &mut out,
            Matrix::zeros(2, 3).view(),
            Matrix::zeros(3, 4).view(),
            false,
        );
    }

    #[test]
    #[should_panic(
        expected = "right operand: a 3x4 view with strides (4, 1) reaches past its 11 values"
    )]
    fn product_refuses_a_view_shorter_than_its_strides() {
        // Views are built only from matrices, which cannot be short; this one is forged here
        // (the fields are visible to this module) to show the check before gemm.
        let data = [0.0; 11];
        let short = View {
            data: &data,
            rows: 3,
            cols: 4,
            row_stride: 4,
            col_stride: 1,
        };
        matmul(Matrix::zeros(2, 3).view(), short);
    }

    #[test]
    #[should_panic(expected = "repeat_row takes a 1 x n matrix")]
    fn repeat_row_refuses_more_than_one_row() {
        Matrix::zeros(2, 3).repeat_row(4);
    }

    #[test]
    #[should_panic(expected = "column sums of a 2x3 matrix go into a 1x3, not a 1x2")]
    fn column_sums_refuse_the_wrong_shape() {
        Matrix::zeros(2, 3).add_column_sums_to(&mut Matrix::zeros(1, 2));
    }

    #[test]
    fn column_sums_and_repeated_rows() {
        let m = Matrix::from_vec(2, 3, vec![1.0, 2.0, 3.0, 10.0, 20.0, 30.0]);
        let mut sums = Matrix::from_vec(1, 3, vec![0.5, 0.0, 0.0]);
        m.add_column_sums_to(&mut sums);
        assert_eq!(sums.data(), [11.5, 22.0, 33.0]);
        assert_eq!(
            sums.repeat_row(2).data(),
            [11.5, 22.0, 33.0, 11.5, 22.0, 33.0]
        );
    }
}
