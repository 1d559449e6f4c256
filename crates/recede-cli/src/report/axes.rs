//! Axes: the time-series panel, the report's mesh (grid, ticks, descriptions) and the
//! frame around a chart.

use plotters::coord::Shift;
use plotters::prelude::*;

use super::common::{
    fmt_sig, sane_range, text_style, DrawError, Scale, DESC_SIZE, LABEL_SIZE, Y_LABEL_AREA,
};
use super::palette;

/// Draws a box around a chart's plotting area (matplotlib's axes frame).
pub(crate) fn frame_box<DB: DrawingBackend, CT: plotters::coord::CoordTranslate>(
    plot: &DrawingArea<DB, CT>,
    s: Scale,
) -> Result<(), DrawError> {
    let area = plot.strip_coord_spec();
    let (w, h) = area.dim_in_pixel();
    let (w, h) = (w as i32, h as i32);
    for k in 0..s.i(1) {
        area.draw(&Rectangle::new(
            [(k, k), (w - 1 - k, h - 1 - k)],
            palette::INK.stroke_width(1),
        ))?;
    }
    Ok(())
}

/// A chart with linear f64 axes.
pub(crate) type Chart<'a, DB> = ChartContext<
    'a,
    DB,
    Cartesian2d<plotters::coord::types::RangedCoordf64, plotters::coord::types::RangedCoordf64>,
>;

/// Builds one time-series panel with the report's mesh: `x_desc` only on the bottom panel.
pub(crate) fn time_panel<'a, DB: DrawingBackend>(
    area: &'a DrawingArea<DB, Shift>,
    xr: (f64, f64),
    yr: (f64, f64),
    x_desc: Option<&str>,
    y_desc: &str,
    s: Scale,
) -> Result<Chart<'a, DB>, DrawError> {
    let (xr, yr) = (sane_range(xr), sane_range(yr));
    let mut chart =
        panel_builder(area, x_desc.is_some(), s).build_cartesian_2d(xr.0..xr.1, yr.0..yr.1)?;
    let fmt = |v: &f64| fmt_sig(*v, 4);
    style_mesh(&mut chart, x_desc, y_desc, s, &fmt, 6)?;
    Ok(chart)
}

/// The chart builder of a time-series panel (margins and label areas, scaled).
pub(crate) fn panel_builder<'a, 'b, DB: DrawingBackend>(
    area: &'a DrawingArea<DB, Shift>,
    bottom: bool,
    s: Scale,
) -> ChartBuilder<'a, 'b, DB> {
    let mut b = ChartBuilder::on(area);
    b.margin_top(s.u(6))
        .margin_left(s.u(10))
        .margin_right(s.u(30))
        .margin_bottom(s.u(4))
        .x_label_area_size(s.u(if bottom { 60 } else { 34 }))
        .y_label_area_size(s.u(Y_LABEL_AREA));
    b
}

/// The mesh every chart uses: major grid, tick labels, axis descriptions, a frame.
pub(crate) fn style_mesh<DB, X, Y>(
    chart: &mut ChartContext<'_, DB, Cartesian2d<X, Y>>,
    x_desc: Option<&str>,
    y_desc: &str,
    s: Scale,
    y_fmt: &dyn Fn(&f64) -> String,
    y_labels: usize,
) -> Result<(), DrawError>
where
    DB: DrawingBackend,
    X: plotters::coord::ranged1d::Ranged<ValueType = f64>
        + plotters::coord::ranged1d::ValueFormatter<f64>,
    Y: plotters::coord::ranged1d::Ranged<ValueType = f64>
        + plotters::coord::ranged1d::ValueFormatter<f64>,
{
    let fmt = |v: &f64| fmt_sig(*v, 4);
    let mut mesh = chart.configure_mesh();
    mesh.bold_line_style(palette::GRID.stroke_width(s.u(1)))
        .light_line_style(palette::GRID_LIGHT.stroke_width(s.u(1)))
        .axis_style(palette::INK.stroke_width(s.u(1)))
        .label_style(text_style(s.f(LABEL_SIZE), palette::INK))
        .axis_desc_style(text_style(s.f(DESC_SIZE), palette::INK))
        .set_all_tick_mark_size(s.u(5))
        .x_labels(10)
        .y_labels(y_labels)
        .max_light_lines(0)
        .x_label_formatter(&fmt)
        .y_label_formatter(y_fmt)
        .y_desc(y_desc);
    if let Some(x) = x_desc {
        mesh.x_desc(x);
    }
    mesh.draw()?;
    frame_box(chart.plotting_area(), s)?;
    Ok(())
}
