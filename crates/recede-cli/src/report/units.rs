//! Axis labels from the run's names, with units where the name is a known quantity (also
//! used by the CLI's summary table).

/// The unit of a state, output or control named `name`, if it is a known quantity.
pub fn unit_of(name: &str) -> Option<&'static str> {
    // `range_1`, `bearing_2`: the quantity before a landmark suffix.
    let base = name.split('_').next().unwrap_or(name);
    let unit = match name {
        "pos_x" | "pos_y" => "m",
        _ => match base {
            "px" | "py" | "x" | "y" | "range" | "s" => "m",
            "theta" | "heading" | "bearing" | "psi" | "phi" | "delta" | "yaw" => "rad",
            "v" | "vx" | "vy" => "m/s",
            "omega" | "w" | "ddelta" => "rad/s",
            "a" | "acc" => "m/s²",
            "alpha" | "domega" => "rad/s²",
            _ => return None,
        },
    };
    Some(unit)
}

/// The axis label for `name`: `px (m)`; the seed's sensor channels keep their symbols
/// (`range r (m)`, `bearing b (rad)`).
pub fn label(name: &str) -> String {
    match (name, unit_of(name)) {
        ("range", _) => "range r (m)".to_string(),
        ("bearing", _) => "bearing b (rad)".to_string(),
        (_, Some(u)) => format!("{name} ({u})"),
        (_, None) => name.to_string(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn known_names_get_units() {
        assert_eq!(label("px"), "px (m)");
        assert_eq!(label("theta"), "theta (rad)");
        assert_eq!(label("omega"), "omega (rad/s)");
        assert_eq!(label("range_2"), "range_2 (m)");
        assert_eq!(label("pos_y"), "pos_y (m)");
        assert_eq!(label("bearing"), "bearing b (rad)");
        assert_eq!(label("q7"), "q7");
    }
}
