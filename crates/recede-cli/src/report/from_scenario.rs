//! The parts of a [`ReportContext`](super::ReportContext) that follow from a scenario's
//! `[model]` and `[[sensors]]` tables: landmarks, which states a sensor measures directly,
//! angle outputs, the sensor title, and the robot's body shape.

use recede::model::PlanarPose;
use recede::scenario::{ModelConfig, SensorConfig};

use super::{FromMeasurement, RobotShape};

/// What the report takes from the sensor list.
#[derive(Debug, Clone, PartialEq)]
pub struct SensorView {
    /// Every landmark of every range-bearing sensor.
    pub landmarks: Vec<[f64; 2]>,
    /// For each of `n_states` states, how one measurement alone gives it (the first sensor
    /// in list order that does wins).
    pub from_measurement: Vec<Option<FromMeasurement>>,
    /// Which outputs are angles (bearings, headings).
    pub angle_outputs: Vec<bool>,
    /// The sensor figure's title.
    pub title: String,
}

fn fmt_point(p: [f64; 2]) -> String {
    if p == [0.0, 0.0] {
        "the origin".to_string()
    } else {
        format!("({}, {})", p[0], p[1])
    }
}

/// The report's view of `sensors` for a model with `n_states` states and planar pose
/// `pose`.
pub fn sensor_view(
    sensors: &[SensorConfig],
    n_states: usize,
    pose: Option<PlanarPose>,
) -> SensorView {
    let mut v = SensorView {
        landmarks: vec![],
        from_measurement: vec![None; n_states],
        angle_outputs: vec![],
        title: String::new(),
    };
    let set = |v: &mut SensorView, state: Option<usize>, m: FromMeasurement| {
        if let Some(slot) = state.and_then(|i| v.from_measurement.get_mut(i)) {
            if slot.is_none() {
                *slot = Some(m);
            }
        }
    };
    let mut names = vec![];
    for s in sensors {
        let off = v.angle_outputs.len();
        match s {
            SensorConfig::RangeBearing { landmarks, .. } => {
                let pts: Vec<[f64; 2]> = landmarks
                    .iter()
                    .map(|l| {
                        [
                            l.first().copied().unwrap_or(0.0),
                            l.get(1).copied().unwrap_or(0.0),
                        ]
                    })
                    .collect();
                if let (Some(p), Some(&first)) = (pose, pts.first()) {
                    for (axis, state) in [(0, p.x), (1, p.y)] {
                        let m = FromMeasurement::RangeBearing {
                            range: off,
                            bearing: off + 1,
                            landmark: first,
                            axis,
                        };
                        set(&mut v, Some(state), m);
                    }
                }
                names.push(match pts.as_slice() {
                    [one] => format!("Range-bearing sensor at {}", fmt_point(*one)),
                    many => format!("Range-bearing to {} landmarks", many.len()),
                });
                for _ in &pts {
                    v.angle_outputs.extend([false, true]);
                }
                v.landmarks.extend(pts);
            }
            SensorConfig::Position { .. } => {
                if let Some(p) = pose {
                    set(&mut v, Some(p.x), FromMeasurement::Output(off));
                    set(&mut v, Some(p.y), FromMeasurement::Output(off + 1));
                }
                names.push("position fix".to_string());
                v.angle_outputs.extend([false, false]);
            }
            SensorConfig::Heading { .. } => {
                if let Some(p) = pose {
                    set(&mut v, p.heading, FromMeasurement::Output(off));
                }
                names.push("heading".to_string());
                v.angle_outputs.push(true);
            }
            SensorConfig::Equations(e) => {
                names.push(format!("{} equation outputs", e.outputs.len()));
                // No flags means no angles; otherwise one flag per output.
                v.angle_outputs.extend(
                    (0..e.outputs.len()).map(|i| e.angles.get(i).copied().unwrap_or(false)),
                );
            }
        }
    }
    v.title = if names.is_empty() {
        "Sensors".to_string()
    } else {
        let mut t = names.join(", ");
        if let Some(c) = t.get(..1) {
            let up = c.to_uppercase();
            t.replace_range(..1, &up);
        }
        t
    };
    v
}

/// The body the figures draw for `model`: a car for a model with a `wheelbase` parameter
/// (the bicycle), whose steering angle is the state named `delta` or `steer`; else a disc.
pub fn robot_shape(model: &ModelConfig, states: &[String]) -> RobotShape {
    let wheelbase = serde_json::to_value(model)
        .ok()
        .and_then(|v| v.get("wheelbase").and_then(serde_json::Value::as_f64));
    match wheelbase {
        Some(wheelbase) => RobotShape::Car {
            wheelbase,
            steer: states
                .iter()
                .position(|s| matches!(s.as_str(), "delta" | "steer" | "steering")),
        },
        None => RobotShape::Unicycle,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_seed_sensor_inverts_the_position() {
        let pose = PlanarPose {
            x: 0,
            y: 1,
            heading: Some(2),
        };
        let seed = [SensorConfig::RangeBearing {
            landmarks: vec![vec![0.0, 0.0]],
            std: vec![0.1, 0.1],
        }];
        let v = sensor_view(&seed, 3, Some(pose));
        assert_eq!(v.title, "Range-bearing sensor at the origin");
        assert_eq!(v.angle_outputs, vec![false, true]);
        assert_eq!(v.landmarks, vec![[0.0, 0.0]]);
        let y = [5.0, 0.9272952180016122];
        let x = v.from_measurement[0].unwrap().value(&y);
        let yy = v.from_measurement[1].unwrap().value(&y);
        assert!(
            (x - 3.0).abs() < 1e-12 && (yy - 4.0).abs() < 1e-12,
            "{x} {yy}"
        );
        assert!(v.from_measurement[2].is_none());
    }

    #[test]
    fn a_fix_and_a_compass_measure_states_directly() {
        let pose = PlanarPose {
            x: 1,
            y: 2,
            heading: Some(0),
        };
        let list = [
            SensorConfig::Position {
                std: vec![0.1, 0.1],
            },
            SensorConfig::Heading { std: 0.01 },
        ];
        let v = sensor_view(&list, 4, Some(pose));
        assert_eq!(v.angle_outputs, vec![false, false, true]);
        assert_eq!(v.from_measurement[0], Some(FromMeasurement::Output(2)));
        assert_eq!(v.from_measurement[1], Some(FromMeasurement::Output(0)));
        assert_eq!(v.from_measurement[2], Some(FromMeasurement::Output(1)));
        assert_eq!(v.from_measurement[3], None);
        assert!(v.landmarks.is_empty());
        assert_eq!(v.title, "Position fix, heading");
        // Without a planar pose nothing is inverted.
        let v = sensor_view(&list, 4, None);
        assert!(v.from_measurement.iter().all(Option::is_none));
    }

    #[test]
    fn the_unicycle_is_a_disc() {
        let states = ["px", "py", "theta"].map(String::from);
        assert_eq!(
            robot_shape(&ModelConfig::Unicycle, &states),
            RobotShape::Unicycle
        );
    }
}
