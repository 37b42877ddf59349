//! NumPy's summation order, so rewards computed here equal Gymnasium's in the last bit.
//!
//! `np.sum` over a contiguous float array adds sequentially below 8 elements, uses 8 interleaved
//! accumulators combined as ((r0+r1)+(r2+r3))+((r4+r5)+(r6+r7)) up to 128 elements (the remainder
//! added after, in order), and splits larger arrays in halves rounded down to a multiple of 8.

use std::ops::Add;

/// Below this many elements NumPy adds one after the other.
const UNROLL: usize = 8;
/// Up to this many elements NumPy uses one unrolled block; above, it recurses on halves.
const BLOCK: usize = 128;

/// `np.sum(values)` in NumPy's order, in the values' own precision.
pub fn sum<T: Copy + Add<Output = T>>(values: &[T]) -> Option<T> {
    let (&first, rest) = values.split_first()?;
    Some(if values.len() < UNROLL {
        rest.iter().fold(first, |acc, &v| acc + v)
    } else if values.len() <= BLOCK {
        unrolled_block(values)
    } else {
        let half = values.len() / 2;
        let half = half - half % UNROLL;
        sum(&values[..half])? + sum(&values[half..])?
    })
}

fn unrolled_block<T: Copy + Add<Output = T>>(values: &[T]) -> T {
    let mut r: [T; UNROLL] = values[..UNROLL].try_into().expect("at least 8 values");
    let whole = values.len() - values.len() % UNROLL;
    for chunk in values[UNROLL..whole].chunks_exact(UNROLL) {
        for (acc, &v) in r.iter_mut().zip(chunk) {
            *acc = *acc + v;
        }
    }
    let combined = ((r[0] + r[1]) + (r[2] + r[3])) + ((r[4] + r[5]) + (r[6] + r[7]));
    values[whole..].iter().fold(combined, |acc, &v| acc + v)
}

/// `np.sum(np.square(values))`, the form every control and contact cost takes.
pub fn sum_of_squares<T: Copy + Add<Output = T> + std::ops::Mul<Output = T> + Default>(
    values: &[T],
) -> T {
    let squares: Vec<T> = values.iter().map(|&v| v * v).collect();
    sum(&squares).unwrap_or_default()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Values chosen so that each addition order gives a different f32 result.
    fn spread(n: usize) -> Vec<f32> {
        (0..n)
            .map(|i| {
                if i % 3 == 0 {
                    1.0e7
                } else {
                    0.75 + i as f32 * 1.0e-3
                }
            })
            .collect()
    }

    #[test]
    fn short_arrays_add_in_order() {
        let v = [1.0e8_f32, 1.0, -1.0e8, 1.0];
        // Sequential: ((1e8 + 1) - 1e8) + 1 = 0 + 1 in f32 (1e8 + 1 rounds to 1e8).
        assert_eq!(sum(&v), Some(1.0));
    }

    #[test]
    fn eight_to_128_use_eight_accumulators() {
        let v = spread(21);
        let mut r = [0.0_f32; 8];
        r.copy_from_slice(&v[..8]);
        for i in 0..8 {
            r[i] += v[8 + i];
        }
        let expected = ((r[0] + r[1]) + (r[2] + r[3]))
            + ((r[4] + r[5]) + (r[6] + r[7]))
            + v[16]
            + v[17]
            + v[18]
            + v[19]
            + v[20];
        assert_eq!(sum(&v), Some(expected));
        let sequential = v.iter().fold(0.0_f32, |a, &b| a + b);
        assert_ne!(
            sum(&v),
            Some(sequential),
            "the test values must tell the orders apart"
        );
    }

    #[test]
    fn long_arrays_split_at_a_multiple_of_eight() {
        let v = spread(348);
        // 348 / 2 = 174, rounded down to 168; 180 > 128 splits again at 88.
        let expected =
            sum(&v[..168]).unwrap() + (sum(&v[168..256]).unwrap() + sum(&v[256..]).unwrap());
        assert_eq!(sum(&v), Some(expected));
    }

    #[test]
    fn empty_sum_of_squares_is_zero() {
        assert_eq!(sum_of_squares::<f64>(&[]), 0.0);
        assert_eq!(sum::<f64>(&[]), None);
    }
}
