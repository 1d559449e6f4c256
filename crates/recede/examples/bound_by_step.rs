//! The estimation limit step by step: over many seeds of a scenario, the mean squared error
//! of the estimate at each step against the mean of the posterior Cramér-Rao bound's
//! variance there (`recede::montecarlo::bound_trace` along each run's truth).
//!
//! ```sh
//! cargo run --release -p recede --example bound_by_step -- SCENARIO [mhe|ekf] [SEEDS]
//! ```
//!
//! `recede montecarlo` reports RMSE / bound per run; the mean of that ratio is below 1 for an
//! estimator at the limit (Jensen's inequality: the bound is on the squared error). Pooled
//! by step, an estimator at the limit is at 1 in every row, and one below it shows where.
//! The last row is each run's last step, where the loop stopped on the estimate.

use recede::model::wrap_angle;
use recede::montecarlo::bound_trace;
use recede::scenario::{EstimatorKind, Scenario};
use recede::sim::LoopSettings;

/// The rows: steps `[ROWS[i], ROWS[i + 1])`.
const ROWS: [usize; 11] = [1, 2, 3, 5, 10, 20, 40, 80, 160, 400, usize::MAX];

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let Some(file) = args.first() else {
        return Err("usage: bound_by_step SCENARIO [mhe|ekf] [SEEDS]".into());
    };
    let mut s = Scenario::from_file(file)?;
    match args.get(1).map(String::as_str) {
        None | Some("mhe") => s.estimator.kind = EstimatorKind::Mhe,
        Some("ekf") => s.estimator.kind = EstimatorKind::Ekf,
        Some(other) => return Err(format!("estimator: mhe or ekf, got {other:?}").into()),
    }
    let seeds: u64 = match args.get(2) {
        Some(v) => v
            .parse()
            .map_err(|_| format!("SEEDS: a count, got {v:?}"))?,
        None => 200,
    };
    let angles = s.model_info().angle_states;
    let nx = angles.len();
    // Per step: sum of squared errors, sum of bound variances, runs.
    let mut sums: Vec<(Vec<f64>, Vec<f64>, usize)> = Vec::new();
    // The same at each run's last step, where the loop stopped: the final truth-goal
    // distance is the estimate's distance plus this error, so no estimator can end nearer
    // the goal on average than the bound there allows.
    let mut at_stop = (vec![0.0; nx], vec![0.0; nx], 0usize);
    for seed in 0..seeds {
        let mut noise = s.noise_source(seed)?;
        let r = recede::scenario::run(&s, &mut noise, &LoopSettings::default())?;
        let Some(trace) = bound_trace(&s, &r)? else {
            continue;
        };
        let last = r.steps.len();
        for k in trace.first..=last {
            if !trace.counted[k - trace.first] {
                continue;
            }
            let (estimate, truth) = match r.steps.get(k) {
                Some(st) => (&st.estimate, &st.truth),
                None => (&r.final_estimate, &r.final_truth),
            };
            if sums.len() <= k {
                sums.resize(k + 1, (vec![0.0; nx], vec![0.0; nx], 0));
            }
            let (err, bound, runs) = &mut sums[k];
            for i in 0..nx {
                let d = estimate[i] - truth[i];
                let d = if angles[i] { wrap_angle(d) } else { d };
                err[i] += d * d;
                bound[i] += trace.variance[k - trace.first][i];
                if k == last {
                    at_stop.0[i] += d * d;
                    at_stop.1[i] += trace.variance[k - trace.first][i];
                }
            }
            *runs += 1;
            at_stop.2 += usize::from(k == last);
        }
    }
    let names = s.model_info().states;
    print!("{:>12} {:>7}", "steps", "errors");
    for n in &names {
        print!("  {:>12}", format!("MSE/bound {n}"));
    }
    println!();
    for w in ROWS.windows(2) {
        let (lo, hi) = (w[0], w[1].min(sums.len()));
        if lo >= hi {
            break;
        }
        let (mut err, mut bound, mut count) = (vec![0.0; nx], vec![0.0; nx], 0);
        for (e, b, c) in &sums[lo..hi] {
            for i in 0..nx {
                err[i] += e[i];
                bound[i] += b[i];
            }
            count += c;
        }
        print!("{:>12} {count:>7}", format!("{lo}..{}", hi - 1));
        for i in 0..nx {
            print!("  {:>12.3}", err[i] / bound[i]);
        }
        println!();
    }
    print!("{:>12} {:>7}", "last step", at_stop.2);
    for i in 0..nx {
        print!("  {:>12.3}", at_stop.0[i] / at_stop.1[i]);
    }
    println!();
    Ok(())
}
