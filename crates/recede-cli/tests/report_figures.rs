//! Every registered figure renders for the seed's record, for a five-state model with
//! seven measurement channels and an EKF, and for a model with no planar pose; its PNG
//! decodes at the size it declares, its SVG parses, and its labels come from the run's
//! names (state, output and control names, the estimator that ran).

mod report_support;

use recede::sim::record::StepRecord;
use recede_cli::report::{self, ReportContext, RobotShape};
use report_support::*;

/// The three kinds of run every figure is drawn for.
fn runs() -> Vec<(&'static str, ReportContext, Vec<StepRecord>)> {
    let (five_ctx, five) = five_state(40);
    let (flat_ctx, flat) = no_pose(40);
    vec![
        ("seed", context(), arc_run(40, [0.0, -0.3])),
        ("five-state", five_ctx, five),
        ("no-pose", flat_ctx, flat),
    ]
}

/// Renders figure `name` for `ctx`: checks that the PNG decodes with the SVG's size and
/// that the SVG parses; returns the SVG's texts.
fn render(name: &str, ctx: &ReportContext, steps: &[StepRecord]) -> Vec<String> {
    let (w, h, _) = decode_png(&png(name, ctx, steps).unwrap());
    let text = svg(name, ctx, steps).unwrap();
    let doc = roxmltree::Document::parse(&text).unwrap_or_else(|e| panic!("{name}: {e}"));
    let root = doc.root_element();
    assert_eq!(root.attribute("width"), Some(w.to_string().as_str()));
    assert_eq!(root.attribute("height"), Some(h.to_string().as_str()));
    root.descendants()
        .filter(|n| n.has_tag_name("text"))
        .filter_map(|n| n.text().map(|t| t.trim().to_string()))
        .collect()
}

fn has(texts: &[String], want: &str) -> bool {
    texts.iter().any(|t| t.contains(want))
}

/// Renders figure `name` for every kind of run it applies to and hands the texts to
/// `check`; the figures that need a planar pose must not apply without one.
fn each_run(name: &str, check: impl Fn(&str, &ReportContext, &[String])) {
    let entry = report::figure(name).unwrap();
    for (kind, ctx, steps) in runs() {
        if !entry.applies(&ctx) {
            assert!(ctx.pose.is_none(), "{name} applies to {kind}");
            continue;
        }
        let texts = render(name, &ctx, &steps);
        assert!(has(&texts, &ctx.scenario_name), "{name}/{kind}: title");
        check(kind, &ctx, &texts);
    }
}

#[test]
fn sensor_has_one_panel_per_output() {
    each_run("sensor", |kind, ctx, texts| {
        for o in &ctx.names.outputs {
            assert!(has(texts, o), "{kind}: panel for {o}: {texts:?}");
        }
        assert!(has(texts, &ctx.sensor_title), "{kind}: title");
    });
    let (_, ctx, steps) = &runs()[0];
    let texts = render("sensor", ctx, steps);
    assert!(has(&texts, "range r (m)") && has(&texts, "bearing b (rad)"));
}

#[test]
fn states_has_one_panel_per_state_and_names_the_estimator() {
    each_run("states", |kind, ctx, texts| {
        for st in &ctx.names.states {
            assert!(has(texts, st), "{kind}: panel for {st}: {texts:?}");
        }
        let label = ctx.estimator_label();
        assert!(has(texts, &format!("{label} starts")), "{kind}: {texts:?}");
        if label != "MHE" {
            assert!(!has(texts, "MHE"), "{kind}: an {label} run labelled MHE");
        }
    });
    let (_, ctx, steps) = &runs()[1];
    let texts = render("states", ctx, steps);
    assert!(has(&texts, "EKF starts") && has(&texts, "omega (rad/s)"));
    assert!(
        has(&texts, "r cos b, r sin b, or measured directly"),
        "{texts:?}"
    );
    let (_, ctx, steps) = &runs()[0];
    let texts = render("states", ctx, steps);
    assert!(has(&texts, "from measurement (r cos b, r sin b)") && has(&texts, "MHE starts"));
}

#[test]
fn path_is_drawn_only_for_a_planar_pose_with_every_landmark() {
    each_run("path", |kind, ctx, texts| {
        let marker = if ctx.landmarks.len() > 1 {
            "landmarks"
        } else {
            "sensor"
        };
        assert!(has(texts, marker), "{kind}: {texts:?}");
    });
    let (_, ctx, _) = &runs()[2];
    assert!(!report::figure("path").unwrap().applies(ctx));
}

#[test]
fn controls_has_one_panel_per_input_with_units() {
    each_run("controls", |kind, ctx, texts| {
        for u in &ctx.names.controls {
            assert!(has(texts, u), "{kind}: panel for {u}: {texts:?}");
        }
    });
    let (_, ctx, steps) = &runs()[1];
    let texts = render("controls", ctx, steps);
    assert!(
        has(&texts, "a (m/s²)") && has(&texts, "alpha (rad/s²)"),
        "{texts:?}"
    );
}

#[test]
fn solve_times_names_the_estimator_that_ran() {
    each_run("solve_times", |kind, ctx, texts| {
        let label = ctx.estimator_label();
        assert!(texts.iter().any(|t| t == &label), "{kind}: {texts:?}");
        if label != "MHE" {
            assert!(!has(texts, "MHE"), "{kind}: an {label} run labelled MHE");
        }
    });
}

#[test]
fn every_registered_figure_is_tested_here() {
    let tested = ["sensor", "states", "path", "controls", "solve_times"];
    let names: Vec<&str> = report::FIGURES.iter().map(|f| f.name).collect();
    assert_eq!(names, tested);
}

#[test]
fn an_ekf_report_never_says_mhe() {
    let (ctx, steps) = five_state(30);
    let arts = report::render_report(&ctx, &steps, &summary(&steps)).unwrap();
    let page = String::from_utf8(arts.last().unwrap().bytes.clone()).unwrap();
    // The page's text, without the inlined images (whose base64 may spell anything).
    let text: String = page
        .split("base64,")
        .enumerate()
        .map(|(i, part)| {
            if i == 0 {
                part
            } else {
                part.split_once('"').map_or("", |p| p.1)
            }
        })
        .collect();
    let page = text;
    assert!(page.contains("EKF solve time"), "summary rows name the EKF");
    assert!(!page.contains("MHE"), "an EKF run labelled MHE");
    assert!(page.contains("estimation RMSE"));
}

#[test]
fn a_model_without_a_planar_pose_has_no_path_and_no_animation_and_says_so() {
    let (ctx, steps) = no_pose(30);
    let arts = report::render_report(&ctx, &steps, &summary(&steps)).unwrap();
    let names: Vec<&str> = arts.iter().map(|a| a.file_name.as_str()).collect();
    assert!(!names.contains(&"path.png") && !names.contains(&report::ANIMATION_FILE));
    assert!(names.contains(&"states.png") && names.contains(&"index.html"));
    let page = String::from_utf8(arts.last().unwrap().bytes.clone()).unwrap();
    assert!(page.contains("id=\"no-plane\""), "the page says why");
    assert!(!page.contains("id=\"img-path\""));
    // A zero-step run of such a model is reported the same way.
    let arts = report::render_report(&ctx, &[], &summary(&[])).unwrap();
    assert!(arts.iter().all(|a| a.file_name != "path.png"));
}

#[test]
fn a_car_is_drawn_as_a_car() {
    let steps = arc_run(30, [0.0, -0.3]);
    let disc = context();
    let car = ReportContext {
        shape: RobotShape::Car {
            wheelbase: 0.5,
            steer: None,
        },
        ..context()
    };
    let a = png("path", &disc, &steps).unwrap();
    let b = png("path", &car, &steps).unwrap();
    assert_ne!(a, b, "the car's body differs from the disc");
    // The car's front edge, 1.25 wheelbases ahead of the rear axle, is drawn where the
    // disc of diameter 0.3 m does not reach.
    let geo = report::path::geometry(&car, &steps).unwrap();
    let last = &steps.last().unwrap().truth;
    let p = (
        last[0] + 1.25 * 0.5 * last[2].cos(),
        last[1] + 1.25 * 0.5 * last[2].sin(),
    );
    let (px, py) = geo.to_pixel(p.0, p.1);
    let at = |img: &[u8], w: u32| {
        let i = 3 * (py as usize * w as usize + px as usize);
        [img[i], img[i + 1], img[i + 2]]
    };
    let (wa, _, ia) = decode_png(&a);
    let (wb, _, ib) = decode_png(&b);
    assert_eq!(
        at(&ia, wa),
        [255, 255, 255],
        "the disc does not reach {p:?}"
    );
    assert_ne!(
        at(&ib, wb),
        [255, 255, 255],
        "the car's front edge at {p:?}"
    );
    assert!(report::animation::render_gif(&car, &steps).is_ok());
}
