//! What the benches share to turn timings into figures.

/// CPU time consumed by the calling thread.
pub fn thread_cpu_seconds() -> f64 {
    let mut now = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: `now` is a valid timespec to write; CLOCK_THREAD_CPUTIME_ID exists on Linux.
    let status = unsafe { libc::clock_gettime(libc::CLOCK_THREAD_CPUTIME_ID, &mut now) };
    assert_eq!(status, 0, "clock_gettime(CLOCK_THREAD_CPUTIME_ID) failed");
    now.tv_sec as f64 + now.tv_nsec as f64 * 1e-9
}

/// The median, or None for no values.
pub fn median(values: &mut [f64]) -> Option<f64> {
    values.sort_by(f64::total_cmp);
    let mid = values.len() / 2;
    match values.len() {
        0 => None,
        n if n % 2 == 1 => Some(values[mid]),
        _ => Some((values[mid - 1] + values[mid]) / 2.0),
    }
}

/// Milliseconds per call over `calls` calls of `f` on `pool`'s threads.
pub fn ms_per_call(
    pool: &rayon::ThreadPool,
    calls: u64,
    mut f: impl FnMut() -> anyhow::Result<()> + Send,
) -> anyhow::Result<f64> {
    pool.install(|| {
        let start = std::time::Instant::now();
        (0..calls).try_for_each(|_| f())?;
        Ok(start.elapsed().as_secs_f64() * 1e3 / calls as f64)
    })
}

/// One side's times per round, and per round its time over the reference side's.
#[derive(Default)]
pub struct Side {
    times: Vec<f64>,
    ratios: Vec<f64>,
}

impl Side {
    pub fn record(&mut self, time: f64, reference_time: f64) {
        self.times.push(time);
        self.ratios.push(time / reference_time);
    }

    /// (median time, median ratio)
    pub fn figures(mut self) -> (f64, f64) {
        (
            median(&mut self.times).unwrap_or(f64::NAN),
            median(&mut self.ratios).unwrap_or(f64::NAN),
        )
    }
}
