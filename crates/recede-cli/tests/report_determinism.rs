//! The same input gives the same bytes.

mod report_support;

use recede_cli::report;
use report_support::*;

#[test]
fn two_renderings_are_byte_identical() {
    let steps = arc_run(45, [0.02, -0.2]);
    let ctx = context();
    let a = report::render_report(&ctx, &steps, &summary(&steps)).unwrap();
    let b = report::render_report(&ctx, &steps, &summary(&steps)).unwrap();
    assert_eq!(a.len(), b.len());
    for (x, y) in a.iter().zip(&b) {
        assert_eq!(x.file_name, y.file_name);
        assert!(
            x.bytes == y.bytes,
            "{} differs between two runs",
            x.file_name
        );
    }
}

#[test]
fn two_written_reports_are_byte_identical() {
    let steps = arc_run(30, [0.0, -0.3]);
    let ctx = context();
    let d1 = fresh_dir("report_determinism_1");
    let d2 = fresh_dir("report_determinism_2");
    let w1 = report::write_report(&d1, &ctx, &steps, &summary(&steps)).unwrap();
    let w2 = report::write_report(&d2, &ctx, &steps, &summary(&steps)).unwrap();
    for (p1, p2) in w1.iter().zip(&w2) {
        assert_eq!(p1.file_name(), p2.file_name());
        assert!(
            std::fs::read(p1).unwrap() == std::fs::read(p2).unwrap(),
            "{} differs",
            p1.display()
        );
    }
}

#[test]
fn different_input_gives_different_figures() {
    let ctx = context();
    let a = png("path", &ctx, &arc_run(30, [0.0, -0.3])).unwrap();
    let b = png("path", &ctx, &arc_run(31, [0.0, -0.3])).unwrap();
    assert!(a != b);
}
