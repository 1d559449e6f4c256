//! Pixel-level checks: the curves are drawn where the data says, and nowhere else.

mod report_support;

use recede_cli::report::{palette, path};
use report_support::*;

fn rgb(c: plotters::style::RGBColor) -> [u8; 3] {
    [c.0, c.1, c.2]
}

#[test]
fn the_path_figure_draws_the_truth_where_it_was() {
    // The estimate is shifted 0.3 m down, so it never covers the truth.
    let steps = arc_run(80, [0.0, -0.3]);
    let ctx = context();
    let geo = path::geometry(&ctx, &steps).unwrap();
    let (w, h, img) = decode_png(&png("path", &ctx, &steps).unwrap());
    assert_eq!((w, h), geo.size);
    let truth = rgb(palette::TRUTH);
    let estimate = rgb(palette::ESTIMATE);
    // The truth line (3 px wide) passes through the pixel of each recorded position, give
    // or take the rounding of the mapping.
    for k in (12..78).step_by(6) {
        let p = &steps[k].truth;
        let at = geo.to_pixel(p[0], p[1]);
        assert!(
            color_near(&img, w, h, at, 2, truth),
            "step {k}: no ground-truth pixel near {at:?} for ({:.3}, {:.3})",
            p[0],
            p[1]
        );
    }
    // The (dashed) estimate is near its own points: within a dash gap of each.
    let mut hits = 0;
    for k in (12..78).step_by(6) {
        let p = &steps[k].estimate;
        if color_near(&img, w, h, geo.to_pixel(p[0], p[1]), 6, estimate) {
            hits += 1;
        }
    }
    assert!(hits >= 9, "estimate drawn near {hits} of 11 points");

    // The plot's empty corner (top left: the arc goes right and up) has no curve at all.
    let (x0, y0) = (geo.x_pixels.0 + 8, geo.y_pixels.0 + 8);
    for y in y0..y0 + 40 {
        for x in x0..x0 + 40 {
            let c = pixel(&img, w, x, y);
            assert_ne!(c, truth, "truth colour at ({x}, {y}) in an empty corner");
            assert_ne!(
                c, estimate,
                "estimate colour at ({x}, {y}) in an empty corner"
            );
        }
    }
    // And the data really is nowhere near that corner.
    let corner = (
        geo.x_range.0 + 48.0 / geo.scale(),
        geo.y_range.1 - 48.0 / geo.scale(),
    );
    assert!(steps
        .iter()
        .all(|s| (s.truth[0] - corner.0).abs() + (s.truth[1] - corner.1).abs() > 0.2));
}

#[test]
fn the_path_figure_fills_the_obstacle_and_marks_the_goal() {
    let steps = arc_run(40, [0.0, -0.3]);
    let ctx = context();
    let geo = path::geometry(&ctx, &steps).unwrap();
    let (w, _, img) = decode_png(&png("path", &ctx, &steps).unwrap());
    let o = ctx.obstacles[0];
    let (cx, cy) = geo.to_pixel(o.x, o.y);
    assert_eq!(pixel(&img, w, cx, cy), rgb(palette::OBSTACLE));
    // The goal is a red cross: its centre is red.
    let (gx, gy) = geo.to_pixel(ctx.goal[0], ctx.goal[1]);
    assert!(color_near(
        &img,
        w,
        geo.size.1,
        (gx, gy),
        1,
        rgb(palette::ALERT)
    ));
    // Outside the obstacle's keep-out circle, between it and the goal, the paper is white.
    let (ex, ey) = geo.to_pixel(2.6, 1.8);
    assert_eq!(pixel(&img, w, ex, ey), [255, 255, 255]);
}

#[test]
fn geometry_maps_the_view_corners_to_the_plot_corners() {
    let steps = arc_run(20, [0.0, 0.0]);
    let geo = path::geometry(&context(), &steps).unwrap();
    assert_eq!(
        geo.to_pixel(geo.x_range.0, geo.y_range.1),
        (geo.x_pixels.0, geo.y_pixels.0)
    );
    assert_eq!(
        geo.to_pixel(geo.x_range.1, geo.y_range.0),
        (geo.x_pixels.1, geo.y_pixels.1)
    );
    assert!(geo.x_pixels.1 <= geo.size.0 as i32 && geo.y_pixels.1 <= geo.size.1 as i32);
    // Every recorded position is inside the view.
    for s in &steps {
        assert!(s.truth[0] > geo.x_range.0 && s.truth[0] < geo.x_range.1);
        assert!(s.truth[1] > geo.y_range.0 && s.truth[1] < geo.y_range.1);
    }
}
