//! The animation: one frame per step (or per stride), its timing, its size, and the robot
//! drawn where the data says.

mod report_support;

use recede_cli::report::{self, animation, palette};
use report_support::*;

fn rgb_of(c: plotters::style::RGBColor) -> [u8; 3] {
    [c.0, c.1, c.2]
}

#[test]
fn one_frame_per_step_at_the_scenario_pace() {
    let steps = arc_run(60, [0.0, -0.3]);
    let ctx = context();
    let bytes = animation::render_gif(&ctx, &steps).unwrap();
    let gif = decode_gif(&bytes);
    let (w, h) = animation::frame_size(&ctx, &steps).unwrap();
    assert_eq!((gif.width, gif.height), (w, h));
    assert_eq!(w, animation::WIDTH);
    assert_eq!(gif.frames.len(), 60, "one frame per step");
    for (i, (_, delay)) in gif.frames.iter().enumerate() {
        let want = if i == 59 {
            animation::FINAL_HOLD_CS
        } else {
            10
        };
        assert_eq!(*delay, want, "frame {i}: delay = dt = 0.1 s = 10/100 s");
    }
    let dir = fresh_dir("report_animation_frames");
    for k in [0, 30, 59] {
        write_png(&dir.join(format!("frame{k}.png")), w, h, &gif.frames[k].0);
    }

    // The robot's body is drawn around the ground truth at each frame, and the MPC's
    // predicted horizon ahead of it.
    let geo = animation::geometry(&ctx, &steps).unwrap();
    for k in [0, 30, 59] {
        let frame = &gif.frames[k].0;
        let t = &steps[k].truth;
        let c = geo.to_pixel(t[0], t[1]);
        let r_px = (0.15 * geo.scale()).round() as i32;
        // Behind the heading mark (which points along theta) the body is filled.
        let back = geo.to_pixel(t[0] - 0.07 * t[2].cos(), t[1] - 0.07 * t[2].sin());
        assert!(
            color_near(frame, w, h, back, 2, rgb_of(palette::ROBOT)),
            "frame {k}: robot body at {back:?}"
        );
        let edge = geo.to_pixel(t[0] - 0.15 * t[2].cos(), t[1] - 0.15 * t[2].sin());
        assert!(
            color_near(frame, w, h, edge, 3, rgb_of(palette::TRUTH)),
            "frame {k}: robot outline at {edge:?} (radius {r_px} px around {c:?})"
        );
        let p = &steps[k].predicted[8];
        assert!(
            color_near(
                frame,
                w,
                h,
                geo.to_pixel(p[0], p[1]),
                3,
                rgb_of(palette::PREDICTED)
            ),
            "frame {k}: predicted horizon"
        );
    }
}

#[test]
fn long_runs_are_strided() {
    let steps = arc_run(450, [0.0, 0.0]);
    let ctx = context();
    let plan = animation::frame_plan(steps.len(), ctx.dt);
    assert!(plan.steps.len() <= animation::MAX_FRAMES);
    assert_eq!(plan.stride, 3);
    let gif = decode_gif(&animation::render_gif(&ctx, &steps).unwrap());
    assert_eq!(gif.frames.len(), plan.steps.len());
    // 449 = 3 * 149 + 2: frames at 0, 3, ..., 447 and the last step, 449.
    assert_eq!(gif.frames.len(), 151);
    assert_eq!(gif.frames[0].1, 30, "delay = stride * dt");
    assert_eq!(gif.frames[149].1, 20, "the short last gap");
    assert_eq!(gif.frames[150].1, animation::FINAL_HOLD_CS);
}

#[test]
fn the_gif_is_byte_identical_across_runs() {
    let steps = arc_run(40, [0.05, -0.1]);
    let ctx = context();
    let a = animation::render_gif(&ctx, &steps).unwrap();
    let b = animation::render_gif(&ctx, &steps).unwrap();
    assert!(a == b);
    assert!(report::ANIMATION_FILE.ends_with(".gif"));
}

#[test]
fn a_single_frame_can_be_rendered_on_its_own() {
    let steps = arc_run(20, [0.0, -0.3]);
    let ctx = context();
    let (w, h) = animation::frame_size(&ctx, &steps).unwrap();
    let rgb = animation::render_frame_rgb(&ctx, &steps, 12).unwrap();
    assert_eq!(rgb.len(), (w * h * 3) as usize);
    let geo = animation::geometry(&ctx, &steps).unwrap();
    let t = &steps[12].truth;
    let back = geo.to_pixel(t[0] - 0.07 * t[2].cos(), t[1] - 0.07 * t[2].sin());
    assert!(color_near(&rgb, w, h, back, 2, rgb_of(palette::ROBOT)));
    let err = animation::render_frame_rgb(&ctx, &steps, 20).unwrap_err();
    assert!(
        matches!(err, report::ReportError::InvalidContext(_)),
        "{err}"
    );
}
