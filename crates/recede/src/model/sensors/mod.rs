//! The built-in sensors, one file each, and [`SensorSuite`], a list of them measured as one
//! sensor (outputs, names and noise channels concatenated in list order).
//!
//! ```
//! use recede::model::{measure, Heading, PositionFix, RangeBearing, Sensor, SensorSuite};
//!
//! let suite = SensorSuite::new(vec![
//!     Sensor::RangeBearing(RangeBearing::new(vec![[0.0, 0.0], [4.0, 0.0]], [0, 1])),
//!     Sensor::Position(PositionFix::default()),
//!     Sensor::Heading(Heading::default()),
//! ]);
//! let y = measure(&suite, &[3.0, 4.0, 0.5]);
//! assert_eq!(y.len(), 4 + 2 + 1);
//! assert_eq!(y[0], 5.0);
//! assert_eq!(&y[4..], &[3.0, 4.0, 0.5]);
//! ```

mod equations;
mod heading;
mod position;
mod range_bearing;

pub use heading::Heading;
pub use position::PositionFix;
pub use range_bearing::RangeBearing;

use super::{Measurement, OutputSink, Scalar, WeightedOutputSink};
use nalgebra::SMatrix;

/// One built-in sensor.
#[derive(Debug, Clone, PartialEq)]
pub enum Sensor {
    /// Range and bearing to known landmarks.
    RangeBearing(RangeBearing),
    /// A position fix.
    Position(PositionFix),
    /// A heading.
    Heading(Heading),
    /// Outputs written as equations of the state.
    Equations(super::equations::EquationOutputs),
}

/// Calls `$body` with `$s` bound to the sensor inside `$sensor`.
macro_rules! each {
    ($sensor:expr, $s:ident => $body:expr) => {
        match $sensor {
            Sensor::RangeBearing($s) => $body,
            Sensor::Position($s) => $body,
            Sensor::Heading($s) => $body,
            Sensor::Equations($s) => $body,
        }
    };
}

impl<const NX: usize> Measurement<NX> for Sensor {
    fn outputs(&self) -> usize {
        each!(self, s => Measurement::<NX>::outputs(s))
    }
    #[inline]
    fn measure_into<S: Scalar>(&self, x: &[S; NX], y: &mut [S]) {
        each!(self, s => s.measure_into(x, y))
    }
    fn simulate_into(&self, x: &[f64; NX], y: &mut [f64]) {
        each!(self, s => s.simulate_into(x, y))
    }
    fn measure_derivatives(&self, x: &[f64; NX], sink: &mut OutputSink<'_, NX>) -> bool {
        each!(self, s => s.measure_derivatives(x, sink))
    }
    fn measure_weighted(
        &self,
        x: &[f64; NX],
        weigh: &mut WeightedOutputSink<'_, NX>,
        hessian: &mut SMatrix<f64, NX, NX>,
    ) -> bool {
        each!(self, s => s.measure_weighted(x, weigh, hessian))
    }
    fn angle_outputs(&self, out: &mut [bool]) {
        each!(self, s => Measurement::<NX>::angle_outputs(s, out))
    }
    fn output_names(&self) -> Vec<String> {
        each!(self, s => Measurement::<NX>::output_names(s))
    }
    fn noise_names(&self) -> Vec<String> {
        each!(self, s => Measurement::<NX>::noise_names(s))
    }
    fn informative(&self, y: &[f64], out: &mut [bool]) {
        each!(self, s => Measurement::<NX>::informative(s, y, out))
    }
    fn position_hint(&self, y: &[f64], informative: &[bool]) -> Option<[f64; 2]> {
        each!(self, s => Measurement::<NX>::position_hint(s, y, informative))
    }
}

/// A list of sensors measured as one: the outputs of sensor 0, then of sensor 1, ...
#[derive(Debug, Clone, PartialEq)]
pub struct SensorSuite {
    sensors: Vec<Sensor>,
    /// Where each sensor's outputs start, and the total at the end.
    offsets: Vec<usize>,
}

impl SensorSuite {
    /// The suite of `sensors`, in order.
    pub fn new(sensors: Vec<Sensor>) -> Self {
        let mut offsets = Vec::with_capacity(sensors.len() + 1);
        let mut at = 0;
        for s in &sensors {
            offsets.push(at);
            // The number of outputs does not depend on the state dimension: count with any.
            at += Measurement::<1>::outputs(s);
        }
        offsets.push(at);
        Self { sensors, offsets }
    }

    /// The seed's sensor: range and bearing to one landmark at the origin.
    pub fn seed() -> Self {
        Self::new(vec![Sensor::RangeBearing(RangeBearing::default())])
    }

    /// The sensors.
    pub fn sensors(&self) -> &[Sensor] {
        &self.sensors
    }

    /// The output range of sensor `i`.
    fn span(&self, i: usize) -> std::ops::Range<usize> {
        self.offsets[i]..self.offsets[i + 1]
    }
}

impl<const NX: usize> Measurement<NX> for SensorSuite {
    fn outputs(&self) -> usize {
        self.offsets[self.sensors.len()]
    }
    #[inline]
    fn measure_into<S: Scalar>(&self, x: &[S; NX], y: &mut [S]) {
        for (i, s) in self.sensors.iter().enumerate() {
            s.measure_into(x, &mut y[self.span(i)]);
        }
    }
    fn simulate_into(&self, x: &[f64; NX], y: &mut [f64]) {
        for (i, s) in self.sensors.iter().enumerate() {
            s.simulate_into(x, &mut y[self.span(i)]);
        }
    }
    fn measure_derivatives(&self, x: &[f64; NX], sink: &mut OutputSink<'_, NX>) -> bool {
        // The built-in sensors have hand-written derivatives and equation sensors their
        // programs; one without (equations with `min` or `max`) sends the whole suite to
        // dual numbers.
        for (i, s) in self.sensors.iter().enumerate() {
            let offset = self.offsets[i];
            let mut shifted = |o: usize, h: f64, g: &_, hh: &_| sink(offset + o, h, g, hh);
            if !s.measure_derivatives(x, &mut shifted) {
                return false;
            }
        }
        true
    }
    fn measure_weighted(
        &self,
        x: &[f64; NX],
        weigh: &mut WeightedOutputSink<'_, NX>,
        hessian: &mut SMatrix<f64, NX, NX>,
    ) -> bool {
        // Each sensor its own way (an equation sensor's one sweep, a built-in sensor's
        // Hessians summed); as for `measure_derivatives`, one without sends the suite to
        // dual numbers.
        for (i, s) in self.sensors.iter().enumerate() {
            let offset = self.offsets[i];
            let mut shifted = |o: usize, h: f64, g: &_| weigh(offset + o, h, g);
            if !s.measure_weighted(x, &mut shifted, hessian) {
                return false;
            }
        }
        true
    }
    fn angle_outputs(&self, out: &mut [bool]) {
        for (i, s) in self.sensors.iter().enumerate() {
            Measurement::<NX>::angle_outputs(s, &mut out[self.span(i)]);
        }
    }
    fn output_names(&self) -> Vec<String> {
        self.sensors
            .iter()
            .flat_map(Measurement::<NX>::output_names)
            .collect()
    }
    fn noise_names(&self) -> Vec<String> {
        self.sensors
            .iter()
            .flat_map(Measurement::<NX>::noise_names)
            .collect()
    }
    fn informative(&self, y: &[f64], out: &mut [bool]) {
        for (i, s) in self.sensors.iter().enumerate() {
            let span = self.span(i);
            Measurement::<NX>::informative(s, &y[span.clone()], &mut out[span]);
        }
    }
    fn position_hint(&self, y: &[f64], informative: &[bool]) -> Option<[f64; 2]> {
        self.sensors.iter().enumerate().find_map(|(i, s)| {
            let span = self.span(i);
            Measurement::<NX>::position_hint(s, &y[span.clone()], &informative[span])
        })
    }
}
