//! `index.html`: one self-contained page (no network, no external CSS or script): the
//! summary table, every figure and the animation inlined as base64 data URIs, and the
//! scenario TOML that produced them.

use std::fmt::Write as _;

use recede::sim::record::{Percentiles, RunSummary};

use super::encode::base64;
use super::{units, Artifact, ReportContext, ANIMATION_FILE, FIGURES};

/// Escapes text for HTML element content and attribute values.
pub fn escape(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&#39;"),
            _ => out.push(c),
        }
    }
    out
}

fn fmt_num(v: f64) -> String {
    if !v.is_finite() {
        return format!("{v}");
    }
    let a = v.abs();
    if a != 0.0 && !(1e-3..1e5).contains(&a) {
        format!("{v:.3e}")
    } else {
        format!("{v:.4}")
    }
}

fn fmt_time(s: f64) -> String {
    if !s.is_finite() {
        return format!("{s}");
    }
    if s < 1e-3 {
        format!("{:.1} µs", s * 1e6)
    } else if s < 1.0 {
        format!("{:.3} ms", s * 1e3)
    } else {
        format!("{s:.3} s")
    }
}

fn fmt_times(p: &Percentiles) -> String {
    format!(
        "{} / {} / {}",
        fmt_time(p.median),
        fmt_time(p.p90),
        fmt_time(p.max)
    )
}

fn fmt_counts(p: &Percentiles) -> String {
    format!("{} / {} / {}", p.median, p.p90, p.max)
}

/// The estimation RMSE per state, `name value unit`, comma-separated.
fn rmse_text(ctx: &ReportContext, rmse: &[f64]) -> String {
    rmse.iter()
        .enumerate()
        .map(|(i, v)| {
            let name = ctx.names.states.get(i).map_or("?", String::as_str);
            match units::unit_of(name) {
                Some(u) => format!("{name} {} {u}", fmt_num(*v)),
                None => format!("{name} {}", fmt_num(*v)),
            }
        })
        .collect::<Vec<_>>()
        .join(", ")
}

/// The rows the page derives from the run's summary; the estimator rows are labelled with
/// the estimator that ran (`MHE`, `EKF`).
pub fn summary_rows(ctx: &ReportContext, s: &RunSummary) -> Vec<(String, String)> {
    let r = |k: &str, v: String| (k.to_string(), v);
    let est = ctx.estimator_label();
    vec![
        r("steps", s.steps.to_string()),
        r(
            "reached the goal",
            if s.reached_goal { "yes" } else { "no" }.to_string(),
        ),
        r("final time", format!("{} s", fmt_num(s.final_time))),
        r(
            "final distance to goal (estimate)",
            format!("{} m", fmt_num(s.final_estimate_distance)),
        ),
        r(
            "final distance to goal (ground truth)",
            format!("{} m", fmt_num(s.final_truth_distance)),
        ),
        r("estimation RMSE", rmse_text(ctx, &s.rmse)),
        r("MPC solve time median / p90 / max", fmt_times(&s.mpc_time)),
        (
            format!("{est} solve time median / p90 / max"),
            fmt_times(&s.estimator_time),
        ),
        r(
            "MPC iterations median / p90 / max",
            fmt_counts(&s.mpc_iterations),
        ),
        (
            format!("{est} iterations median / p90 / max"),
            fmt_counts(&s.estimator_iterations),
        ),
        r("MPC fallbacks", s.mpc_fallbacks.to_string()),
        (
            format!("{est} fallbacks"),
            s.estimator_fallbacks.to_string(),
        ),
    ]
}

const STYLE: &str = "\
body{font-family:'DejaVu Sans',system-ui,-apple-system,'Segoe UI',Roboto,Helvetica,Arial,sans-serif;\
margin:0;color:#111;background:#f6f7f9;line-height:1.45}\
main{max-width:1060px;margin:0 auto;padding:24px 20px 48px}\
h1{font-size:1.6em;margin:0.2em 0 0.1em}h2{font-size:1.2em;margin:1.6em 0 0.5em}\
.sub{color:#555;margin:0 0 1em}\
nav a{margin-right:1em;color:#1f77b4;text-decoration:none}nav a:hover{text-decoration:underline}\
table{border-collapse:collapse;background:#fff;box-shadow:0 1px 2px rgba(0,0,0,.08)}\
th,td{padding:6px 14px;border-bottom:1px solid #e4e6ea;text-align:left;vertical-align:top}\
th{font-weight:600;color:#333;white-space:nowrap}td{font-variant-numeric:tabular-nums}\
figure{margin:0 0 1.2em;background:#fff;padding:12px;box-shadow:0 1px 2px rgba(0,0,0,.08)}\
figure img{display:block;max-width:100%;height:auto;margin:0 auto}\
figcaption{color:#444;font-size:0.92em;margin-top:8px}figcaption a{color:#1f77b4}\
pre{background:#fff;padding:12px 14px;overflow:auto;box-shadow:0 1px 2px rgba(0,0,0,.08);\
font-size:0.88em}\
.ok{color:#2ca02c;font-weight:600}.bad{color:#d62728;font-weight:600}";

fn find<'a>(artifacts: &'a [Artifact], name: &str) -> Option<&'a Artifact> {
    artifacts.iter().find(|a| a.file_name == name)
}

/// Renders the page from the context, the summary and the already-rendered files
/// (`NAME.png` of each of [`FIGURES`] and `animation.gif`; missing ones are left out).
pub fn render_page(ctx: &ReportContext, summary: &RunSummary, artifacts: &[Artifact]) -> String {
    let name = escape(&ctx.scenario_name);
    let mut h = String::with_capacity(1 << 20);
    h.push_str("<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n");
    h.push_str("<meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">\n");
    let _ = writeln!(h, "<title>recede report: {name}</title>");
    let _ = writeln!(h, "<style>{STYLE}</style>\n</head>\n<body>\n<main>");
    let _ = writeln!(h, "<h1>recede run report: {name}</h1>");
    let verdict = if summary.reached_goal {
        "<span class=\"ok\">reached the goal</span>"
    } else {
        "<span class=\"bad\">did not reach the goal</span>"
    };
    let _ = writeln!(
        h,
        "<p class=\"sub\">{} steps of {} s, {verdict}.</p>",
        summary.steps,
        super::common::fmt_sig(ctx.dt, 6)
    );
    h.push_str("<nav>");
    h.push_str("<a href=\"#summary\">Summary</a>");
    for fig in FIGURES {
        let stem = fig.name;
        if find(artifacts, &format!("{stem}.png")).is_some() {
            let _ = write!(h, "<a href=\"#fig-{stem}\">{}</a>", fig.heading);
        }
    }
    if find(artifacts, ANIMATION_FILE).is_some() {
        h.push_str("<a href=\"#animation\">Animation</a>");
    }
    h.push_str("<a href=\"#scenario\">Scenario</a></nav>\n");

    h.push_str("<h2 id=\"summary\">Summary</h2>\n<table>\n");
    let _ = writeln!(h, "<tr><th>scenario</th><td>{name}</td></tr>");
    for (k, v) in ctx
        .summary_rows
        .iter()
        .cloned()
        .chain(summary_rows(ctx, summary))
    {
        let _ = writeln!(h, "<tr><th>{}</th><td>{}</td></tr>", escape(&k), escape(&v));
    }
    h.push_str("</table>\n");

    for fig in FIGURES {
        let stem = fig.name;
        let png_name = format!("{stem}.png");
        let Some(png) = find(artifacts, &png_name) else {
            continue;
        };
        let svg_name = format!("{stem}.svg");
        let _ = writeln!(h, "<h2 id=\"fig-{stem}\">{}</h2>", fig.heading);
        let _ = write!(
            h,
            "<figure><img id=\"img-{stem}\" alt=\"{} figure\" src=\"data:image/png;base64,",
            escape(fig.heading)
        );
        h.push_str(&base64(&png.bytes));
        let _ = write!(
            h,
            "\"><figcaption>{} Files: <a href=\"{png_name}\">{png_name}</a>",
            escape(&fig.caption(ctx))
        );
        if find(artifacts, &svg_name).is_some() {
            let _ = write!(h, ", <a href=\"{svg_name}\">{svg_name}</a>");
        }
        h.push_str(".</figcaption></figure>\n");
    }

    if ctx.pose.is_none() {
        h.push_str(
            "<p id=\"no-plane\" class=\"sub\">This model declares no planar pose (position \
             and heading states), so the report has no path figure and no animation.</p>\n",
        );
    }

    if let Some(gif) = find(artifacts, ANIMATION_FILE) {
        h.push_str("<h2 id=\"animation\">Animation</h2>\n");
        h.push_str(
            "<figure><img id=\"img-animation\" alt=\"animation of the run\" \
             src=\"data:image/gif;base64,",
        );
        h.push_str(&base64(&gif.bytes));
        let _ = writeln!(
            h,
            "\"><figcaption>The robot (a circle of its diameter with its heading, or a car), \
             its path so far, the estimate, and the MPC's predicted horizon at each step, played at \
             the scenario's pace. File: <a href=\"{ANIMATION_FILE}\">{ANIMATION_FILE}</a>.\
             </figcaption></figure>"
        );
    }

    h.push_str("<h2 id=\"scenario\">Scenario</h2>\n");
    h.push_str("<p class=\"sub\">The scenario TOML that produced this run.</p>\n");
    let _ = writeln!(
        h,
        "<pre id=\"scenario-toml\"><code>{}</code></pre>",
        escape(&ctx.scenario_toml)
    );
    h.push_str("</main>\n</body>\n</html>\n");
    h
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn escapes_markup() {
        assert_eq!(
            escape("<a href=\"x\">&'</a>"),
            "&lt;a href=&quot;x&quot;&gt;&amp;&#39;&lt;/a&gt;"
        );
    }

    #[test]
    fn time_formatting_picks_units() {
        assert_eq!(fmt_time(25e-6), "25.0 µs");
        assert_eq!(fmt_time(0.0123), "12.300 ms");
        assert_eq!(fmt_time(2.5), "2.500 s");
    }
}
