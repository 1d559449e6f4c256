use crate::model::{lift, Scalar};

/// A round obstacle in the plane of the first two state components.
///
/// The constraint keeps the robot's centre at least `clearance` (robot radius plus
/// obstacle radius) from the obstacle's centre, written as the smooth
/// `clearance^2 - |p - c|^2 <= 0` (the same feasible set as the distance form, but with
/// a derivative at the centre too).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct CircleObstacle {
    /// Centre x coordinate, m.
    pub x: f64,
    /// Centre y coordinate, m.
    pub y: f64,
    /// Required centre-to-centre distance, m.
    pub clearance: f64,
}

impl CircleObstacle {
    /// The constraint value `clearance^2 - |p - c|^2` (feasible when `<= 0`).
    #[inline]
    pub fn constraint<S: Scalar>(&self, px: S, py: S) -> S {
        let dx = px - self.x;
        let dy = py - self.y;
        lift::<S>(self.clearance * self.clearance) - dx * dx - dy * dy
    }

    /// The signed distance from the robot's centre to the keep-out circle (negative inside).
    pub fn distance(&self, px: f64, py: f64) -> f64 {
        ((px - self.x).powi(2) + (py - self.y).powi(2)).sqrt() - self.clearance
    }
}
