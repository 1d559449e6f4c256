//! Synthetic closed-loop records for the report tests: a unicycle driving an arc, seen by
//! the range-bearing sensor at the origin, with deterministic "noise".

#![allow(dead_code)]

use recede::estimator::Outcome;
use recede::model::PlanarPose;
use recede::sim::record::RecordNames;
use recede::sim::record::{Percentiles, RunSummary, SolveRecord, StepRecord};
use recede::solver::SolveStatus;
use recede_cli::report::{FromMeasurement, Obstacle, ReportContext, RobotShape};

/// Sample time of the synthetic runs.
pub const DT: f64 = 0.1;
/// Step at which the synthetic estimator starts.
pub const MHE_START: usize = 10;
/// MPC horizon of the synthetic runs.
pub const HORIZON: usize = 12;

/// Deterministic pseudo-noise in [-1, 1].
fn wobble(k: usize, salt: f64) -> f64 {
    ((k as f64) * 12.9898 + salt * 78.233).sin()
}

fn step_unicycle(x: [f64; 3], u: [f64; 2], dt: f64) -> [f64; 3] {
    [
        x[0] + dt * u[0] * x[2].cos(),
        x[1] + dt * u[0] * x[2].sin(),
        x[2] + dt * u[1],
    ]
}

/// `n` steps of a robot driving an arc from the origin (v = 0.4 m/s, omega = 0.25 rad/s);
/// the estimate is the truth shifted by `estimate_offset` (x, y) once the MHE has started.
pub fn arc_run(n: usize, estimate_offset: [f64; 2]) -> Vec<StepRecord> {
    let mut x: [f64; 3] = [0.0, 0.0, 0.0];
    let mut out = Vec::with_capacity(n);
    for k in 0..n {
        let u_cmd = [0.4, 0.25];
        let u_app = [0.4 + 0.002 * wobble(k, 1.0), 0.25 + 0.02 * wobble(k, 2.0)];
        let r = (x[0] * x[0] + x[1] * x[1]).sqrt();
        let b = x[1].atan2(x[0]);
        let started = k >= MHE_START;
        let noisy = if started {
            [r + 0.01 * wobble(k, 3.0), b + 0.03 * wobble(k, 4.0)]
        } else {
            [r, b]
        };
        let est = if started {
            [x[0] + estimate_offset[0], x[1] + estimate_offset[1], x[2]]
        } else {
            x
        };
        let mut predicted = vec![est];
        for _ in 0..HORIZON {
            let last = *predicted.last().unwrap();
            predicted.push(step_unicycle(last, u_cmd, DT));
        }
        out.push(StepRecord {
            step: k,
            t: k as f64 * DT,
            truth: x.to_vec(),
            estimate: est.to_vec(),
            reference: vec![3.0, 3.0, 0.0],
            measurement_clean: vec![r, b],
            measurement: noisy.to_vec(),
            control_commanded: u_cmd.to_vec(),
            control_applied: u_app.to_vec(),
            mpc: SolveRecord {
                status: Outcome::Solved(if k == 37 {
                    SolveStatus::MaxIterations
                } else {
                    SolveStatus::Converged
                }),
                iterations: 6 + (k % 5),
                time_s: 40e-6 * (1.0 + 0.5 * wobble(k, 5.0).abs()),
                fallback: k == 37,
            },
            estimator: started.then(|| SolveRecord {
                status: Outcome::Solved(SolveStatus::Converged),
                iterations: 4 + (k % 3),
                time_s: 60e-6 * (1.0 + 0.3 * wobble(k, 6.0).abs()),
                fallback: false,
            }),
            predicted: predicted.iter().map(|p| p.to_vec()).collect(),
        });
        x = step_unicycle(x, u_app, DT);
    }
    out
}

/// A context for [`arc_run`]: goal at (3, 3), one obstacle, unicycle bounds.
pub fn context() -> ReportContext {
    ReportContext {
        scenario_name: "synthetic-arc".to_string(),
        dt: DT,
        names: seed_names("mhe"),
        angle_outputs: vec![false, true],
        sensor_title: "Range-bearing sensor at the origin".to_string(),
        from_measurement: (0..2)
            .map(|axis| {
                Some(FromMeasurement::RangeBearing {
                    range: 0,
                    bearing: 1,
                    landmark: [0.0, 0.0],
                    axis,
                })
            })
            .chain([None])
            .collect(),
        pose: Some(PlanarPose {
            x: 0,
            y: 1,
            heading: Some(2),
        }),
        shape: RobotShape::Unicycle,
        landmarks: vec![[0.0, 0.0]],
        goal: [3.0, 3.0, 0.0],
        robot_diameter: 0.3,
        obstacles: vec![Obstacle {
            x: 2.6,
            y: 0.6,
            diameter: 0.4,
        }],
        reference_path: vec![],
        control_lower: vec![-0.6, -std::f64::consts::FRAC_PI_4],
        control_upper: vec![0.6, std::f64::consts::FRAC_PI_4],
        scenario_toml: "name = \"synthetic-arc\"\n[robot]\ndiameter = 0.3\n# <not> & html\n"
            .to_string(),
        summary_rows: vec![("seed".to_string(), "42".to_string())],
    }
}

/// The seed's record names, with `estimator` as the estimator that ran.
pub fn seed_names(estimator: &str) -> RecordNames {
    RecordNames {
        states: ["px", "py", "theta"].map(String::from).to_vec(),
        angle_states: vec![false, false, true],
        controls: ["v", "omega"].map(String::from).to_vec(),
        outputs: ["range", "bearing"].map(String::from).to_vec(),
        estimator: estimator.to_string(),
    }
}

/// [`arc_run`] as a five-state model `[px, py, theta, v, omega]` (the dynamic unicycle),
/// with two more controls-as-states, three landmarks (six outputs) plus a heading.
pub fn five_state(n: usize) -> (ReportContext, Vec<StepRecord>) {
    let mut steps = arc_run(n, [0.05, -0.05]);
    for s in &mut steps {
        for v in [&mut s.truth, &mut s.estimate, &mut s.reference] {
            v.extend([0.4, 0.25]);
        }
        for p in &mut s.predicted {
            p.extend([0.4, 0.25]);
        }
        let (x, y, th) = (s.truth[0], s.truth[1], s.truth[2]);
        let mut clean = vec![];
        for l in [[0.0, 0.0], [4.0, 0.0], [0.0, 4.0]] {
            let (dx, dy) = (x - l[0], y - l[1]);
            clean.extend([(dx * dx + dy * dy).sqrt(), dy.atan2(dx)]);
        }
        clean.push(th);
        s.measurement = clean.iter().map(|c| c + 0.01).collect();
        s.measurement_clean = clean;
        s.control_commanded = vec![0.01, -0.02];
        s.control_applied = vec![0.011, -0.021];
    }
    let mut ctx = context();
    ctx.names = RecordNames {
        states: ["px", "py", "theta", "v", "omega"]
            .map(String::from)
            .to_vec(),
        angle_states: vec![false, false, true, false, false],
        controls: ["a", "alpha"].map(String::from).to_vec(),
        outputs: [
            "range_0",
            "bearing_0",
            "range_1",
            "bearing_1",
            "range_2",
            "bearing_2",
            "heading",
        ]
        .map(String::from)
        .to_vec(),
        estimator: "ekf".to_string(),
    };
    ctx.angle_outputs = vec![false, true, false, true, false, true, true];
    ctx.landmarks = vec![[0.0, 0.0], [4.0, 0.0], [0.0, 4.0]];
    ctx.from_measurement.extend([None, None]);
    ctx.from_measurement[2] = Some(FromMeasurement::Output(6));
    ctx.sensor_title = "Range-bearing to 3 landmarks, heading".to_string();
    ctx.control_lower = vec![-1.0, -2.0];
    ctx.control_upper = vec![1.0, 2.0];
    (ctx, steps)
}

/// [`arc_run`] as a model with no planar pose: states `q0`, `q1` (its x and y), one
/// output `q0` measured, one control.
pub fn no_pose(n: usize) -> (ReportContext, Vec<StepRecord>) {
    let mut steps = arc_run(n, [0.0, 0.0]);
    for s in &mut steps {
        for v in [&mut s.truth, &mut s.estimate, &mut s.reference] {
            v.truncate(2);
        }
        for p in &mut s.predicted {
            p.truncate(2);
        }
        s.measurement_clean = vec![s.truth[0]];
        s.measurement = vec![s.truth[0] + 0.01];
        s.control_commanded.truncate(1);
        s.control_applied.truncate(1);
    }
    let mut ctx = context();
    ctx.names = RecordNames {
        states: ["q0", "q1"].map(String::from).to_vec(),
        angle_states: vec![false, false],
        controls: ["torque"].map(String::from).to_vec(),
        outputs: ["q0_meas"].map(String::from).to_vec(),
        estimator: "mhe".to_string(),
    };
    ctx.pose = None;
    ctx.landmarks = vec![];
    ctx.obstacles = vec![];
    ctx.angle_outputs = vec![false];
    ctx.from_measurement = vec![Some(FromMeasurement::Output(0)), None];
    ctx.sensor_title = "Encoder".to_string();
    ctx.goal = [f64::NAN; 3];
    ctx.control_lower = vec![-1.0];
    ctx.control_upper = vec![1.0];
    (ctx, steps)
}

/// A summary matching [`arc_run`] roughly.
pub fn summary(steps: &[StepRecord]) -> RunSummary {
    let mpc: Vec<f64> = steps.iter().map(|s| s.mpc.time_s).collect();
    let mhe: Vec<f64> = steps
        .iter()
        .filter_map(|s| s.estimator.as_ref().map(|e| e.time_s))
        .collect();
    RunSummary {
        steps: steps.len(),
        reached_goal: false,
        final_time: steps.last().map_or(0.0, |s| s.t),
        final_estimate_distance: 1.25,
        final_truth_distance: 1.5,
        rmse: vec![0.01, 0.02, 0.03],
        mpc_time: Percentiles::of(&mpc),
        estimator_time: Percentiles::of(&mhe),
        mpc_iterations: Percentiles::of(
            &steps
                .iter()
                .map(|s| s.mpc.iterations as f64)
                .collect::<Vec<_>>(),
        ),
        estimator_iterations: Percentiles::default(),
        mpc_fallbacks: 1,
        estimator_fallbacks: 0,
    }
}

/// A fresh, empty folder under the test target's temporary directory.
pub fn fresh_dir(name: &str) -> std::path::PathBuf {
    let dir = std::path::Path::new(env!("CARGO_TARGET_TMPDIR")).join(name);
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// A decoded PNG: `(width, height, RGB pixels)`.
pub fn decode_png(bytes: &[u8]) -> (u32, u32, Vec<u8>) {
    let mut dec = png::Decoder::new(std::io::Cursor::new(bytes));
    dec.set_transformations(png::Transformations::EXPAND);
    let mut reader = dec.read_info().unwrap();
    let mut buf = vec![0; reader.output_buffer_size().unwrap()];
    let info = reader.next_frame(&mut buf).unwrap();
    buf.truncate(info.buffer_size());
    assert_eq!(info.color_type, png::ColorType::Rgb, "figures are RGB PNGs");
    (info.width, info.height, buf)
}

/// Writes RGB pixels as a PNG (to look at a GIF frame).
pub fn write_png(path: &std::path::Path, w: u32, h: u32, rgb: &[u8]) {
    let file = std::fs::File::create(path).unwrap();
    let mut enc = png::Encoder::new(std::io::BufWriter::new(file), w, h);
    enc.set_color(png::ColorType::Rgb);
    enc.set_depth(png::BitDepth::Eight);
    enc.write_header().unwrap().write_image_data(rgb).unwrap();
}

/// A decoded GIF: its screen size and each frame composited onto the previous ones
/// (RGB), with its delay in 1/100 s.
pub struct DecodedGif {
    /// Logical screen width.
    pub width: u32,
    /// Logical screen height.
    pub height: u32,
    /// `(RGB pixels, delay)` of each frame.
    pub frames: Vec<(Vec<u8>, u16)>,
}

/// Decodes a GIF and composites its frames (disposal "keep", transparent pixels kept).
pub fn decode_gif(bytes: &[u8]) -> DecodedGif {
    let mut opts = gif::DecodeOptions::new();
    opts.set_color_output(gif::ColorOutput::RGBA);
    let mut dec = opts.read_info(std::io::Cursor::new(bytes)).unwrap();
    let (w, h) = (u32::from(dec.width()), u32::from(dec.height()));
    let mut canvas = vec![255u8; (w * h * 3) as usize];
    let mut frames = vec![];
    while let Some(f) = dec.read_next_frame().unwrap() {
        for y in 0..usize::from(f.height) {
            for x in 0..usize::from(f.width) {
                let src = (y * usize::from(f.width) + x) * 4;
                if f.buffer[src + 3] == 0 {
                    continue;
                }
                let (cx, cy) = (x + usize::from(f.left), y + usize::from(f.top));
                let dst = (cy * w as usize + cx) * 3;
                canvas[dst..dst + 3].copy_from_slice(&f.buffer[src..src + 3]);
            }
        }
        frames.push((canvas.clone(), f.delay));
    }
    DecodedGif {
        width: w,
        height: h,
        frames,
    }
}

/// The RGB colour at `(x, y)` of a row-major RGB image `w` wide.
pub fn pixel(rgb: &[u8], w: u32, x: i32, y: i32) -> [u8; 3] {
    let i = (y as usize * w as usize + x as usize) * 3;
    [rgb[i], rgb[i + 1], rgb[i + 2]]
}

/// Whether a pixel of exactly `color` lies within `radius` px of `(x, y)`.
pub fn color_near(
    rgb: &[u8],
    w: u32,
    h: u32,
    (x, y): (i32, i32),
    radius: i32,
    color: [u8; 3],
) -> bool {
    for dy in -radius..=radius {
        for dx in -radius..=radius {
            let (px, py) = (x + dx, y + dy);
            if px >= 0
                && py >= 0
                && (px as u32) < w
                && (py as u32) < h
                && pixel(rgb, w, px, py) == color
            {
                return true;
            }
        }
    }
    false
}

/// Decodes standard padded base64 (RFC 4648); panics on anything else.
pub fn base64_decode(s: &str) -> Vec<u8> {
    let val = |c: u8| -> u32 {
        match c {
            b'A'..=b'Z' => u32::from(c - b'A'),
            b'a'..=b'z' => u32::from(c - b'a') + 26,
            b'0'..=b'9' => u32::from(c - b'0') + 52,
            b'+' => 62,
            b'/' => 63,
            _ => panic!("not base64: {:?}", c as char),
        }
    };
    let bytes = s.as_bytes();
    assert_eq!(bytes.len() % 4, 0, "padded base64");
    let mut out = Vec::with_capacity(bytes.len() / 4 * 3);
    for chunk in bytes.chunks(4) {
        let pad = chunk.iter().filter(|&&c| c == b'=').count();
        let mut n = 0u32;
        for &c in &chunk[..4 - pad] {
            n = (n << 6) | val(c);
        }
        n <<= 6 * pad as u32;
        let three = [(n >> 16) as u8, (n >> 8) as u8, n as u8];
        out.extend_from_slice(&three[..3 - pad]);
    }
    out
}

/// A decoded PNG of any 8-bit colour type, converted to RGB (e.g. a browser screenshot).
pub fn decode_png_to_rgb(bytes: &[u8]) -> (u32, u32, Vec<u8>) {
    let mut dec = png::Decoder::new(std::io::Cursor::new(bytes));
    dec.set_transformations(png::Transformations::EXPAND | png::Transformations::STRIP_16);
    let mut reader = dec.read_info().unwrap();
    let mut buf = vec![0; reader.output_buffer_size().unwrap()];
    let info = reader.next_frame(&mut buf).unwrap();
    buf.truncate(info.buffer_size());
    let channels = info.color_type.samples();
    let rgb = match channels {
        3 => buf,
        4 => buf
            .chunks_exact(4)
            .flat_map(|p| [p[0], p[1], p[2]])
            .collect(),
        1 => buf.iter().flat_map(|&g| [g, g, g]).collect(),
        2 => buf
            .chunks_exact(2)
            .flat_map(|p| [p[0], p[0], p[0]])
            .collect(),
        _ => unreachable!(),
    };
    (info.width, info.height, rgb)
}

/// Renders the registered figure `name` as PNG.
pub fn png(
    name: &str,
    ctx: &ReportContext,
    steps: &[StepRecord],
) -> Result<Vec<u8>, recede_cli::report::ReportError> {
    recede_cli::report::figure(name)
        .unwrap_or_else(|| panic!("no figure {name}"))
        .png(ctx, steps)
}

/// Renders the registered figure `name` as SVG.
pub fn svg(
    name: &str,
    ctx: &ReportContext,
    steps: &[StepRecord],
) -> Result<String, recede_cli::report::ReportError> {
    recede_cli::report::figure(name)
        .unwrap_or_else(|| panic!("no figure {name}"))
        .svg(ctx, steps)
}
