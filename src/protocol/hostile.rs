//! Hostile input for the tests that feed the nodes what a network could: numbers that are now
//! and then NaN, infinite or huge, and encoded messages replaced by random bytes, cut short or
//! overwritten in places. One set, so that every such test draws from the same kinds of damage.

use rand::Rng;
use rand_chacha::ChaCha8Rng;

/// The values no measurement, reward or action should be and a network can still carry.
pub const SPECIALS: [f64; 10] = [
    f64::NAN,
    f64::INFINITY,
    f64::NEG_INFINITY,
    1e300,
    -1e300,
    3.5e38,
    -4e38,
    0.0,
    -0.0,
    f64::MIN_POSITIVE,
];

/// A special value with probability `special`, else uniform in `-range..range`.
pub fn value(rng: &mut ChaCha8Rng, special: f64, range: f64) -> f64 {
    if rng.random_bool(special) {
        SPECIALS[rng.random_range(0..SPECIALS.len())]
    } else {
        rng.random_range(-range..range)
    }
}

/// `bytes` damaged in 3 cases of `3 + intact`, each kind alike: replaced by up to `max_len`
/// random bytes, cut short, or with 1-5 bytes overwritten; in the others, as they were.
pub fn damaged(mut bytes: Vec<u8>, rng: &mut ChaCha8Rng, intact: u32, max_len: usize) -> Vec<u8> {
    let kind = rng.random_range(0..3 + intact);
    if kind >= 3 {
        return bytes;
    }
    if bytes.is_empty() || kind == 0 {
        return (0..rng.random_range(0..max_len))
            .map(|_| rng.random())
            .collect();
    }
    if kind == 1 {
        bytes.truncate(rng.random_range(0..bytes.len()));
    } else {
        for _ in 0..rng.random_range(1..6) {
            let at = rng.random_range(0..bytes.len());
            bytes[at] = rng.random();
        }
    }
    bytes
}
