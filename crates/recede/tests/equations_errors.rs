//! Every error class of equation models and sensors, with the messages a user sees: they
//! name the equation (field and index), its text and the 1-based column.

use recede::model::equations::{
    EquationDynamics, EquationError, EquationMeasurement, EquationModel, EquationModelSpec,
    EquationOutputSpec, EquationOutputs, Equations, PoseSpec,
};
use recede::model::{Dynamics, PlanarPose};

fn names(v: &[&str]) -> Vec<String> {
    v.iter().map(|s| s.to_string()).collect()
}

fn err(spec: &EquationModelSpec) -> EquationError {
    EquationModel::new(spec).expect_err("the spec is invalid")
}

#[test]
fn errors_name_the_equation_and_column() {
    let bicycle = |rhs: &[&str]| EquationModelSpec {
        states: names(&["px", "py", "theta", "delta"]),
        controls: names(&["v", "delta_rate"]),
        parameters: vec![("wheelbase".into(), 0.3)],
        equations: Equations::Rhs(names(rhs)),
        angles: names(&["theta"]),
        pose: None,
    };
    let ok = [
        "v*cos(theta)",
        "v*sin(theta)",
        "v*tan(delta)/wheelbase",
        "delta_rate",
    ];
    assert!(EquationModel::new(&bicycle(&ok)).is_ok());

    let e = err(&bicycle(&[ok[0], ok[1], "v*tan(delta)/L", ok[3]]));
    assert!(matches!(e, EquationError::UnknownSymbol { ref name, .. } if name == "L"));
    assert_eq!(
        e.to_string(),
        "rhs[2] (\"v*tan(delta)/L\"), column 14: unknown symbol 'L'"
    );

    let e = err(&bicycle(&[ok[0], "v*sin(theta, 1)", ok[2], ok[3]]));
    assert!(matches!(
        e,
        EquationError::WrongArity { expected: 1, found: 2, ref at, .. } if at.column == 3 && at.index == 1
    ));
    assert_eq!(
        e.to_string(),
        "rhs[1] (\"v*sin(theta, 1)\"), column 3: sin() takes 1 argument, found 2"
    );
    let e = err(&bicycle(&[ok[0], ok[1], ok[2], "atan2(v)"]));
    assert!(
        e.to_string()
            .ends_with("column 1: atan2() takes 2 arguments, found 1"),
        "{e}"
    );

    let e = err(&bicycle(&[ok[0], ok[1], ok[2], "sine(v)"]));
    assert!(matches!(e, EquationError::UnknownFunction { ref name, .. } if name == "sine"));

    let e = err(&bicycle(&[ok[0], ok[1], "v*tan(delta/wheelbase", ok[3]]));
    assert!(matches!(e, EquationError::Syntax { ref at, .. } if at.column == 22 && at.index == 2));
    assert!(
        e.to_string()
            .starts_with("rhs[2] (\"v*tan(delta/wheelbase\"), column 22: syntax error"),
        "{e}"
    );
    let e = err(&bicycle(&["v*cos(theta)) ", ok[1], ok[2], ok[3]]));
    assert!(matches!(e, EquationError::Syntax { ref at, .. } if at.column == 13));

    let e = err(&bicycle(&ok[..3]));
    assert_eq!(
        e,
        EquationError::CountMismatch {
            field: "rhs",
            what: "states",
            expected: 4,
            found: 3,
            hint: "every state needs exactly one equation, in state order",
        }
    );
    assert_eq!(
        e.to_string(),
        "4 states but 3 rhs equations: every state needs exactly one equation, in state order"
    );

    let mut twice = bicycle(&ok);
    twice.controls[1] = "delta".into();
    let e = err(&twice);
    assert_eq!(
        e.to_string(),
        "'delta' is declared twice (as a state and as a control)"
    );
    let mut twice = bicycle(&ok);
    twice.parameters.push(("wheelbase".into(), 0.4));
    assert!(matches!(
        err(&twice),
        EquationError::DuplicateName {
            first: "parameter",
            second: "parameter",
            ..
        }
    ));

    let mut reserved = bicycle(&ok);
    reserved.parameters.push(("pi".into(), 3.0));
    assert!(matches!(err(&reserved), EquationError::ReservedName { .. }));
    let mut invalid = bicycle(&ok);
    invalid.states[0] = "p x".into();
    assert!(matches!(
        err(&invalid),
        EquationError::InvalidName { kind: "state", .. }
    ));
    let mut nan = bicycle(&ok);
    nan.parameters[0].1 = f64::NAN;
    assert!(matches!(
        err(&nan),
        EquationError::NonFiniteParameter { .. }
    ));
    let mut angle = bicycle(&ok);
    angle.angles = names(&["phi"]);
    assert_eq!(
        err(&angle).to_string(),
        "angle 'phi' is not a declared state"
    );
    let mut pose = bicycle(&ok);
    pose.pose = Some(PoseSpec {
        x: "px".into(),
        y: "y".into(),
        heading: None,
    });
    assert_eq!(err(&pose).to_string(), "pose y 'y' is not a declared state");

    // The Rust type's dimensions must match the spec's.
    assert_eq!(
        EquationDynamics::<3, 2>::new(&bicycle(&ok)).unwrap_err(),
        EquationError::DimensionMismatch {
            what: "states",
            expected: 3,
            found: 4
        }
    );
    let car = EquationDynamics::<4, 2>::new(&bicycle(&ok)).unwrap();
    assert_eq!(car.planar_pose(), None);
    let with_pose = EquationModelSpec {
        pose: Some(PoseSpec {
            x: "px".into(),
            y: "py".into(),
            heading: Some("theta".into()),
        }),
        ..bicycle(&ok)
    };
    let car = EquationDynamics::<4, 2>::new(&with_pose).unwrap();
    assert_eq!(
        car.planar_pose(),
        Some(PlanarPose {
            x: 0,
            y: 1,
            heading: Some(2)
        })
    );
}

#[test]
fn output_errors() {
    let spec = EquationOutputSpec {
        states: names(&["px", "py"]),
        parameters: vec![("lx".into(), 1.0)],
        outputs: names(&["px - lx", "py - ly"]),
        names: vec![],
        angles: vec![false, false],
    };
    let e = EquationOutputs::new(&spec).unwrap_err();
    assert_eq!(
        e.to_string(),
        "outputs[1] (\"py - ly\"), column 6: unknown symbol 'ly'"
    );
    let flags = EquationOutputSpec {
        angles: vec![false],
        ..spec.clone()
    };
    assert!(matches!(
        EquationOutputs::new(&flags).unwrap_err(),
        EquationError::CountMismatch {
            field: "outputs",
            ..
        }
    ));
    let ok = EquationOutputSpec {
        outputs: names(&["px - lx", "py"]),
        ..spec
    };
    let outputs = EquationOutputs::new(&ok).unwrap();
    assert_eq!(outputs.output_names(), ["y0", "y1"]);
    assert!(matches!(
        EquationMeasurement::<3>::new(&ok).unwrap_err(),
        EquationError::DimensionMismatch { what: "states", .. }
    ));
}
