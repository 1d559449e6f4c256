//! Statistics of per-run values and of solve times.

use super::*;

/// Mean, median, 95th percentile and maximum of the finite values of a per-run quantity.
/// With no value (every run failed) the count is 0 and `summary.json` has nulls.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Stats {
    /// How many finite values the statistics cover.
    pub count: usize,
    /// Mean.
    pub mean: f64,
    /// Median.
    pub median: f64,
    /// 95th percentile (nearest rank).
    pub p95: f64,
    /// Maximum.
    pub max: f64,
}

impl Stats {
    /// The statistics of the finite values of `values` (all zero when there are none).
    pub fn of(values: impl IntoIterator<Item = f64>) -> Self {
        let mut v: Vec<f64> = values.into_iter().filter(|x| x.is_finite()).collect();
        if v.is_empty() {
            return Self::default();
        }
        v.sort_by(f64::total_cmp);
        let n = v.len();
        Self {
            count: n,
            mean: v.iter().sum::<f64>() / n as f64,
            median: quantile(&v, 0.5),
            p95: quantile(&v, 0.95),
            max: v[n - 1],
        }
    }
}

impl Serialize for Stats {
    fn serialize<S: serde::Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        use serde::ser::SerializeStruct;
        let value = |v: f64| (self.count > 0).then_some(v);
        let mut s = serializer.serialize_struct("Stats", 5)?;
        s.serialize_field("count", &self.count)?;
        s.serialize_field("mean", &value(self.mean))?;
        s.serialize_field("median", &value(self.median))?;
        s.serialize_field("p95", &value(self.p95))?;
        s.serialize_field("max", &value(self.max))?;
        s.end()
    }
}

/// The `q` quantile of sorted `v` (nearest rank, as [`Percentiles::of`]).
pub(super) fn quantile(v: &[f64], q: f64) -> f64 {
    v[((v.len() - 1) as f64 * q).round() as usize]
}

/// Percentiles of solve times over all solves of all runs, s. The mean and the maximum are
/// exact; the percentiles come from logarithmic bins and are within 1.2 % of the exact ones.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize)]
pub struct TimePercentiles {
    /// Number of solves.
    pub solves: usize,
    /// Mean.
    pub mean: f64,
    /// Median.
    pub p50: f64,
    /// 90th percentile.
    pub p90: f64,
    /// 99th percentile.
    pub p99: f64,
    /// Maximum.
    pub max: f64,
}

/// Solve times collected over many runs in bounded memory: logarithmic bins of 1.2 %
/// relative width from 1 ns to 1000 s, plus the exact count, sum and maximum.
#[derive(Debug, Clone)]
pub(super) struct TimeHistogram {
    counts: Vec<u64>,
    solves: usize,
    sum: f64,
    max: f64,
}

/// The lower edge of the first bin, s; anything shorter falls into bin 0.
const HIST_LOW: f64 = 1e-9;
/// Bins per decade (a bin spans a factor 10^(1/200), 1.16 %).
const HIST_PER_DECADE: f64 = 200.0;
/// Decades covered above [`HIST_LOW`]; anything longer falls into the last bin.
const HIST_DECADES: usize = 12;

impl TimeHistogram {
    pub(super) fn new() -> Self {
        Self {
            counts: vec![0; HIST_DECADES * HIST_PER_DECADE as usize + 1],
            solves: 0,
            sum: 0.0,
            max: 0.0,
        }
    }

    pub(super) fn add(&mut self, times: &[f64]) {
        let last = self.counts.len() - 1;
        for &t in times {
            if !t.is_finite() || t < 0.0 {
                continue;
            }
            self.solves += 1;
            self.sum += t;
            self.max = self.max.max(t);
            let bin = if t <= HIST_LOW {
                0
            } else {
                ((t / HIST_LOW).log10() * HIST_PER_DECADE).floor() as usize + 1
            };
            self.counts[bin.min(last)] += 1;
        }
    }

    /// The `q` quantile (nearest rank), as the geometric middle of its bin, at most the
    /// maximum.
    fn quantile(&self, q: f64) -> f64 {
        let rank = ((self.solves - 1) as f64 * q).round() as u64;
        let mut seen = 0u64;
        for (bin, &c) in self.counts.iter().enumerate() {
            seen += c;
            if seen > rank {
                let value = if bin == 0 {
                    HIST_LOW
                } else {
                    HIST_LOW * 10f64.powf((bin as f64 - 0.5) / HIST_PER_DECADE)
                };
                return value.min(self.max);
            }
        }
        self.max
    }

    pub(super) fn percentiles(&self) -> TimePercentiles {
        if self.solves == 0 {
            return TimePercentiles::default();
        }
        TimePercentiles {
            solves: self.solves,
            mean: self.sum / self.solves as f64,
            p50: self.quantile(0.5),
            p90: self.quantile(0.9),
            p99: self.quantile(0.99),
            max: self.max,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stats_use_finite_values_and_nearest_rank() {
        let s = Stats::of([3.0, 1.0, f64::NAN, 2.0, f64::INFINITY]);
        assert_eq!(s.count, 3);
        assert_eq!((s.mean, s.median, s.p95, s.max), (2.0, 2.0, 3.0, 3.0));
        assert_eq!(Stats::of([]), Stats::default());
        let v: Vec<f64> = (1..=100).map(f64::from).collect();
        let s = Stats::of(v);
        assert_eq!((s.median, s.p95, s.max), (51.0, 95.0, 100.0));
    }

    #[test]
    fn time_percentiles_are_within_the_bin_width() {
        // Times spread over five decades, as solve times are.
        let times: Vec<f64> = (0..20_000)
            .map(|i| 1e-6 * 10f64.powf(5.0 * ((i * 7919) % 20_000) as f64 / 20_000.0))
            .collect();
        let mut h = TimeHistogram::new();
        h.add(&times[..10_000]);
        h.add(&times[10_000..]);
        h.add(&[f64::NAN, -1.0]);
        let p = h.percentiles();
        let mut sorted = times.clone();
        sorted.sort_by(f64::total_cmp);
        assert_eq!(p.solves, 20_000);
        assert_eq!(p.max, sorted[19_999]);
        for (got, q) in [(p.p50, 0.5), (p.p90, 0.9), (p.p99, 0.99)] {
            let exact = quantile(&sorted, q);
            assert!((got / exact - 1.0).abs() < 0.012, "q {q}: {got} vs {exact}");
        }
        let exact_mean = times.iter().sum::<f64>() / 20_000.0;
        assert!((p.mean / exact_mean - 1.0).abs() < 1e-12);
        assert_eq!(
            TimeHistogram::new().percentiles(),
            TimePercentiles::default()
        );
        // Out of range on both sides.
        let mut h = TimeHistogram::new();
        h.add(&[0.0, 1e-12, 5e4]);
        let p = h.percentiles();
        assert_eq!((p.solves, p.max), (3, 5e4));
        assert!(p.p50 <= 1e-9);
    }
}
