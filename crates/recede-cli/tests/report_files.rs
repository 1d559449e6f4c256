//! The report writes every file, each decodes with the expected pixel size, and failures
//! leave no file behind.

mod report_support;

use std::collections::BTreeSet;

use recede_cli::report::{self, animation, controls, path, sensor, solve_times, states};
use report_support::*;

fn expected_names() -> BTreeSet<String> {
    let mut names: BTreeSet<String> = report::FIGURES
        .iter()
        .flat_map(|f| [format!("{}.png", f.name), format!("{}.svg", f.name)])
        .collect();
    names.insert("animation.gif".to_string());
    names.insert("index.html".to_string());
    names
}

fn files_in(dir: &std::path::Path) -> BTreeSet<String> {
    std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect()
}

#[test]
fn writes_every_file_and_only_those() {
    let steps = arc_run(80, [0.0, -0.3]);
    let dir = fresh_dir("report_files_all");
    let written = report::write_report(&dir, &context(), &steps, &summary(&steps)).unwrap();
    let names: BTreeSet<String> = written
        .iter()
        .map(|p| p.file_name().unwrap().to_string_lossy().into_owned())
        .collect();
    assert_eq!(names, expected_names());
    assert_eq!(written.len(), names.len());
    assert!(written.iter().all(|p| p.parent() == Some(dir.as_path())));
    // No temporary file is left next to them.
    assert_eq!(files_in(&dir), expected_names());
    assert_eq!(written.last().unwrap().file_name().unwrap(), "index.html");
    for p in &written {
        assert!(
            std::fs::metadata(p).unwrap().len() > 100,
            "{} is empty",
            p.display()
        );
    }
}

#[test]
fn pngs_decode_with_the_documented_sizes() {
    let steps = arc_run(50, [0.0, -0.3]);
    let ctx = context();
    let path_size = path::geometry(&ctx, &steps).unwrap().size;
    assert_eq!(path_size.0, path::WIDTH);
    let cases = [
        ("sensor", png("sensor", &ctx, &steps).unwrap(), sensor::SIZE),
        ("states", png("states", &ctx, &steps).unwrap(), states::SIZE),
        ("path", png("path", &ctx, &steps).unwrap(), path_size),
        (
            "controls",
            png("controls", &ctx, &steps).unwrap(),
            controls::SIZE,
        ),
        (
            "solve_times",
            png("solve_times", &ctx, &steps).unwrap(),
            solve_times::SIZE,
        ),
    ];
    for (name, bytes, size) in cases {
        assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n", "{name}: PNG signature");
        let (w, h, rgb) = decode_png(&bytes);
        assert_eq!((w, h), size, "{name}: pixel size");
        // Something is drawn: plenty of non-white pixels, and the background is white.
        let inked = rgb
            .chunks_exact(3)
            .filter(|p| p != &[255, 255, 255])
            .count();
        let total = (w * h) as usize;
        assert!(
            inked > total / 50,
            "{name}: only {inked} of {total} pixels drawn"
        );
        assert!(inked < total / 2, "{name}: {inked} of {total} pixels drawn");
        assert_eq!(pixel(&rgb, w, 1, 1), [255, 255, 255], "{name}: white paper");
    }
}

#[test]
fn svgs_parse_as_xml_with_the_documented_sizes() {
    let steps = arc_run(50, [0.0, -0.3]);
    let ctx = context();
    let path_size = path::geometry(&ctx, &steps).unwrap().size;
    let cases = [
        ("sensor", svg("sensor", &ctx, &steps).unwrap(), sensor::SIZE),
        ("states", svg("states", &ctx, &steps).unwrap(), states::SIZE),
        ("path", svg("path", &ctx, &steps).unwrap(), path_size),
        (
            "controls",
            svg("controls", &ctx, &steps).unwrap(),
            controls::SIZE,
        ),
        (
            "solve_times",
            svg("solve_times", &ctx, &steps).unwrap(),
            solve_times::SIZE,
        ),
    ];
    for (name, svg, (w, h)) in cases {
        let doc = roxmltree::Document::parse(&svg).unwrap_or_else(|e| panic!("{name}: {e}"));
        let root = doc.root_element();
        assert_eq!(root.tag_name().name(), "svg", "{name}");
        assert_eq!(
            root.attribute("width"),
            Some(w.to_string().as_str()),
            "{name}"
        );
        assert_eq!(
            root.attribute("height"),
            Some(h.to_string().as_str()),
            "{name}"
        );
        let texts: Vec<String> = root
            .descendants()
            .filter(|n| n.has_tag_name("text"))
            .filter_map(|n| n.text().map(|t| t.trim().to_string()))
            .collect();
        assert!(
            texts.iter().any(|t| t.contains("synthetic-arc")),
            "{name}: title names the scenario: {texts:?}"
        );
        assert!(
            texts.iter().any(|t| t.contains("(m)") || t.contains("(s)")),
            "{name}: axis labels with units"
        );
        let shapes = root
            .descendants()
            .filter(|n| {
                n.has_tag_name("polyline") || n.has_tag_name("path") || n.has_tag_name("circle")
            })
            .count();
        assert!(shapes > 10, "{name}: {shapes} shapes");
    }
}

#[test]
fn the_gif_decodes_with_one_frame_per_step() {
    let steps = arc_run(30, [0.0, -0.3]);
    let ctx = context();
    let bytes = animation::render_gif(&ctx, &steps).unwrap();
    assert_eq!(&bytes[..6], b"GIF89a");
    let gif = decode_gif(&bytes);
    assert_eq!(
        (gif.width, gif.height),
        animation::frame_size(&ctx, &steps).unwrap()
    );
    assert_eq!(gif.frames.len(), 30);
}

#[test]
fn a_rerun_replaces_the_files() {
    let dir = fresh_dir("report_files_rerun");
    let a = arc_run(20, [0.0, 0.0]);
    report::write_report(&dir, &context(), &a, &summary(&a)).unwrap();
    let first = std::fs::read(dir.join("path.png")).unwrap();
    let b = arc_run(25, [0.0, -0.2]);
    report::write_report(&dir, &context(), &b, &summary(&b)).unwrap();
    assert_ne!(std::fs::read(dir.join("path.png")).unwrap(), first);
    assert_eq!(files_in(&dir), expected_names());
}

#[test]
fn bad_input_is_an_error_and_writes_nothing() {
    // A run of zero steps is not bad input: its report says so (tests/robust_results.rs).
    let empty = fresh_dir("report_files_empty");
    report::write_report(&empty, &context(), &[], &summary(&[])).unwrap();
    assert_eq!(files_in(&empty), expected_names());
    let dir = fresh_dir("report_files_bad");
    let steps = arc_run(5, [0.0, 0.0]);
    for dt in [0.0, -0.1, f64::NAN, f64::INFINITY] {
        let mut ctx = context();
        ctx.dt = dt;
        let err = report::write_report(&dir, &ctx, &steps, &summary(&steps)).unwrap_err();
        assert!(err.to_string().contains("dt"), "{err}");
    }
    assert!(files_in(&dir).is_empty(), "{:?}", files_in(&dir));
}

#[test]
fn a_folder_that_cannot_be_written_is_an_io_error() {
    let dir = fresh_dir("report_files_blocked");
    // A file where the report folder should be.
    let blocked = dir.join("not-a-folder");
    std::fs::write(&blocked, b"x").unwrap();
    let steps = arc_run(5, [0.0, 0.0]);
    let err = report::write_report(&blocked, &context(), &steps, &summary(&steps)).unwrap_err();
    assert!(matches!(err, report::ReportError::Io { .. }), "{err}");
    assert_eq!(files_in(&dir), BTreeSet::from(["not-a-folder".to_string()]));
}

#[test]
fn non_finite_records_are_drawn_without_failing() {
    let mut steps = arc_run(40, [0.0, -0.3]);
    steps[12].truth = vec![f64::NAN, f64::NAN, f64::NAN];
    steps[13].estimate = vec![f64::INFINITY, 0.0, f64::NEG_INFINITY];
    steps[14].measurement = vec![f64::NAN, f64::NAN];
    steps[15].predicted = vec![vec![1e300, -1e300, 0.0], vec![f64::NAN, 0.0, 0.0]];
    steps[16].mpc.time_s = 0.0;
    steps[17].mpc.time_s = f64::NAN;
    steps[18].control_applied = vec![f64::NAN, f64::INFINITY];
    steps[19].truth = vec![1e308, -1e308, 1e308];
    steps[20].measurement = vec![-1e308, 1e308];
    steps[21].control_commanded = vec![1e308, -1e308];
    let arts = report::render_report(&context(), &steps, &summary(&steps)).unwrap();
    assert_eq!(arts.len(), expected_names().len());
    // Still decodable, still the right size.
    let path_png = &arts
        .iter()
        .find(|a| a.file_name == "path.png")
        .unwrap()
        .bytes;
    let (w, _, _) = decode_png(path_png);
    assert_eq!(w, path::WIDTH);
}

#[test]
fn a_tracking_scenario_with_a_wide_plane_keeps_equal_scales() {
    let ctx = report::ReportContext {
        reference_path: (0..=24).map(|k| [0.5 * k as f64, 1.0]).collect(),
        goal: [12.0, 1.0, 0.0],
        obstacles: vec![],
        ..context()
    };
    let steps = arc_run(30, [0.0, 0.0]);
    let geo = path::geometry(&ctx, &steps).unwrap();
    let sx = f64::from(geo.x_pixels.1 - geo.x_pixels.0) / (geo.x_range.1 - geo.x_range.0);
    let sy = f64::from(geo.y_pixels.1 - geo.y_pixels.0) / (geo.y_range.1 - geo.y_range.0);
    assert!((sx - sy).abs() / sx < 0.01, "scales {sx} vs {sy}");
    assert!(geo.x_range.0 < 0.0 && geo.x_range.1 > 12.0);
    let (w, h, _) = decode_png(&png("path", &ctx, &steps).unwrap());
    assert_eq!((w, h), geo.size);
    assert!(h < w, "a wide plane gives a wide figure: {w} x {h}");
}
