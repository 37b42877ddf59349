//! The two tests a preregistered comparison reports, computed as SciPy computes them:
//! Welch's t (`scipy.stats.ttest_ind(a, b, equal_var=False)`) and the Mann-Whitney U test
//! with its exact null distribution (`scipy.stats.mannwhitneyu(a, b, method="exact")`, which,
//! like this one, is not corrected for ties). tests/python/test_experiment_grid.py checks both
//! against SciPy.

use serde::{Deserialize, Serialize};
use statrs::distribution::{ContinuousCDF, StudentsT};

/// What a test asks of sample `a` against sample `b`.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Alternative {
    /// `a` tends to be greater than `b` (one-sided).
    #[default]
    Greater,
    /// `a` tends to be less than `b` (one-sided).
    Less,
    TwoSided,
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Welch {
    pub t: f64,
    /// Welch-Satterthwaite degrees of freedom.
    pub df: f64,
    pub p: f64,
}

/// Welch's t test; `None` when either sample has fewer than two values or neither varies.
pub fn welch(a: &[f64], b: &[f64], alternative: Alternative) -> Option<Welch> {
    let (mean_a, var_a) = mean_and_variance(a, 1)?;
    let (mean_b, var_b) = mean_and_variance(b, 1)?;
    let (se_a, se_b) = (var_a / a.len() as f64, var_b / b.len() as f64);
    let se = (se_a + se_b).sqrt();
    if se == 0.0 || !se.is_finite() {
        return None;
    }
    let t = (mean_a - mean_b) / se;
    let df = (se_a + se_b).powi(2)
        / (se_a.powi(2) / (a.len() - 1) as f64 + se_b.powi(2) / (b.len() - 1) as f64);
    let distribution = StudentsT::new(0.0, 1.0, df).ok()?;
    let p = match alternative {
        Alternative::Greater => distribution.sf(t),
        Alternative::Less => distribution.cdf(t),
        Alternative::TwoSided => (2.0 * distribution.sf(t.abs())).min(1.0),
    };
    Some(Welch { t, df, p })
}

/// Mean and variance, the squared deviations divided by the count less `ddof` (NumPy's
/// `ddof`: 0 for the values' own spread, 1 for Bessel's correction); `None` unless there are
/// more than `ddof` values.
pub fn mean_and_variance(values: &[f64], ddof: usize) -> Option<(f64, f64)> {
    if values.len() <= ddof {
        return None;
    }
    let mean = values.iter().sum::<f64>() / values.len() as f64;
    let squares = values.iter().map(|v| (v - mean).powi(2)).sum::<f64>();
    Some((mean, squares / (values.len() - ddof) as f64))
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct MannWhitney {
    /// U of sample `a`: the pairs in which `a`'s value is the greater, ties counting one half.
    pub u: f64,
    pub p: f64,
}

/// The Mann-Whitney U test, its p-value from the exact distribution of U when no two values
/// tie (as SciPy's exact method: with ties, U is rounded down first); `None` when a sample is
/// empty or a value is not finite.
pub fn mann_whitney_exact(a: &[f64], b: &[f64], alternative: Alternative) -> Option<MannWhitney> {
    if a.is_empty() || b.is_empty() || a.iter().chain(b).any(|v| !v.is_finite()) {
        return None;
    }
    let u_a: f64 = a
        .iter()
        .map(|x| {
            b.iter()
                .map(|y| match x.total_cmp(y) {
                    std::cmp::Ordering::Greater => 1.0,
                    std::cmp::Ordering::Equal => 0.5,
                    std::cmp::Ordering::Less => 0.0,
                })
                .sum::<f64>()
        })
        .sum();
    let pairs = (a.len() * b.len()) as f64;
    let distribution = u_distribution(a.len(), b.len());
    // P(U >= u), U's values being whole numbers.
    let at_least = |u: f64| distribution[u.floor() as usize..].iter().sum::<f64>();
    let p = match alternative {
        Alternative::Greater => at_least(u_a),
        Alternative::Less => at_least(pairs - u_a),
        Alternative::TwoSided => (2.0 * at_least(u_a.max(pairs - u_a))).min(1.0),
    };
    Some(MannWhitney { u: u_a, p })
}

/// P(U = u) for u in 0..=m*n, U being the count of (a, b) pairs with a > b among m values of
/// `a` and n of `b` in random order. The greatest value is one of `a`'s with chance m/(m+n),
/// and then beats all n of `b`'s: p(m, n, u) = m/(m+n) p(m-1, n, u-n) + n/(m+n) p(m, n-1, u).
fn u_distribution(m: usize, n: usize) -> Vec<f64> {
    // row[j] is p(i, j, .) for the current i.
    let mut row: Vec<Vec<f64>> = (0..=n).map(|_| vec![1.0]).collect();
    for i in 1..=m {
        let previous = std::mem::take(&mut row);
        row.push(vec![1.0]);
        for j in 1..=n {
            let (from_a, from_b) = (i as f64 / (i + j) as f64, j as f64 / (i + j) as f64);
            let mut p = vec![0.0; i * j + 1];
            for (u, &q) in previous[j].iter().enumerate() {
                p[u + j] += from_a * q;
            }
            for (u, &q) in row[j - 1].iter().enumerate() {
                p[u] += from_b * q;
            }
            row.push(p);
        }
    }
    row.pop().expect("n + 1 entries")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_u_distribution_counts_the_orders() {
        // m = 2, n = 2: of the 6 orders, U = 0, 1, 2, 2, 3, 4 pairs.
        let p = u_distribution(2, 2);
        let sixths: Vec<f64> = p.iter().map(|q| q * 6.0).collect();
        for (got, want) in sixths.iter().zip([1.0, 1.0, 2.0, 1.0, 1.0]) {
            assert!((got - want).abs() < 1e-12, "{sixths:?}");
        }
        let total: f64 = u_distribution(7, 5).iter().sum();
        assert!((total - 1.0).abs() < 1e-12);
    }

    #[test]
    fn complete_separation_is_the_least_likely_order() {
        let (a, b) = ([4.0, 5.0, 6.0], [1.0, 2.0, 3.0]);
        let test = mann_whitney_exact(&a, &b, Alternative::Greater).unwrap();
        assert_eq!(test.u, 9.0);
        // One order of C(6, 3) = 20.
        assert!((test.p - 0.05).abs() < 1e-12, "{test:?}");
        let less = mann_whitney_exact(&a, &b, Alternative::Less).unwrap();
        assert!((less.p - 1.0).abs() < 1e-12, "{less:?}");
        let both = mann_whitney_exact(&a, &b, Alternative::TwoSided).unwrap();
        assert!((both.p - 0.1).abs() < 1e-12, "{both:?}");
        // Ties: scipy.stats.mannwhitneyu([1, 2, 2, 3], [2, 3, 4], alternative="greater",
        // method="exact") gives U 2.5 and p 0.9428571428571428 (U rounded down to 2).
        let tied = mann_whitney_exact(
            &[1.0, 2.0, 2.0, 3.0],
            &[2.0, 3.0, 4.0],
            Alternative::Greater,
        );
        let tied = tied.unwrap();
        assert_eq!(tied.u, 2.5);
        assert!((tied.p - 0.9428571428571428).abs() < 1e-12, "{tied:?}");
    }

    #[test]
    fn welch_matches_a_hand_computed_case() {
        // Means 2 and 5, sample variances 1 and 4, n = 3 each: t = -3 / sqrt(5/3),
        // df = (5/3)^2 / ((1/3)^2 / 2 + (4/3)^2 / 2) = 50/17.
        let test = welch(&[1.0, 2.0, 3.0], &[3.0, 5.0, 7.0], Alternative::Less).unwrap();
        assert!((test.t + 3.0 / (5.0f64 / 3.0).sqrt()).abs() < 1e-12);
        assert!((test.df - 50.0 / 17.0).abs() < 1e-12);
        let greater = welch(&[1.0, 2.0, 3.0], &[3.0, 5.0, 7.0], Alternative::Greater).unwrap();
        assert!((test.p + greater.p - 1.0).abs() < 1e-12);
        // scipy.stats.ttest_ind([1, 2, 3], [3, 5, 7], equal_var=False, alternative="less")
        assert!((test.p - 0.05223944334236096).abs() < 1e-9, "{test:?}");
    }

    #[test]
    fn too_few_or_unvarying_values_give_no_test() {
        assert!(welch(&[1.0], &[2.0, 3.0], Alternative::Greater).is_none());
        assert!(welch(&[1.0, 1.0], &[2.0, 2.0], Alternative::Greater).is_none());
        assert!(mann_whitney_exact(&[], &[2.0], Alternative::Greater).is_none());
        assert!(mann_whitney_exact(&[f64::NAN], &[2.0], Alternative::Greater).is_none());
    }
}
