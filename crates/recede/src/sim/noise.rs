//! Actuator and sensor noise: seeded ChaCha streams, or a recorded sequence replayed from CSV.
//!
//! Every step of a closed-loop run draws one [`StepNoise`]: the actuator noise `dv`, `domega`
//! added to the commanded control, and the sensor noise `dr`, `dalpha` added to the range
//! and bearing. A [`NoiseSource`] produces them, either
//!
//! - [`NoiseSource::Gaussian`]: zero-mean Gaussian noise from four independent ChaCha8
//!   streams (one per noise source) derived from one `u64` seed. The draw of step `k` is a
//!   pure function of `(seed, source, k)`: a run is reproducible bit for bit whatever order
//!   the steps are sampled in, and the four sources never share random numbers; or
//! - [`NoiseSource::Replay`]: a recorded sequence, typically read from a CSV file with the
//!   header `step,dv,domega,dr,dalpha` ([`CSV_HEADER`]) by [`read_csv`] and written by
//!   [`write_csv`] / [`write_csv_file`] so that it reads back bit-exactly.
//!
//! ```
//! use recede::sim::noise::{NoiseSource, StepNoise};
//!
//! let mut a = NoiseSource::gaussian([0.001, 0.026], [0.001, 0.026], 7).unwrap();
//! let mut b = NoiseSource::gaussian([0.001, 0.026], [0.001, 0.026], 7).unwrap();
//! assert_eq!(a.sample(3).unwrap(), b.sample(3).unwrap());
//!
//! let recorded: Vec<StepNoise> = (0..4).map(|k| a.sample(k).unwrap()).collect();
//! let csv = recede::sim::noise::to_csv_string(&recorded);
//! let mut replay = NoiseSource::Replay(recede::sim::noise::parse_csv(&csv).unwrap());
//! assert_eq!(replay.sample(2).unwrap(), recorded[2]);
//! assert!(replay.sample(4).is_err()); // the recording has no step 4
//! ```

use rand_chacha::rand_core::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use std::fmt::Write as _;
use std::io::Write;
use std::path::{Path, PathBuf};

/// The exact header line of a noise CSV file.
pub const CSV_HEADER: &str = "step,dv,domega,dr,dalpha";

/// The column names of a noise CSV file, in order.
const COLUMNS: [&str; 5] = ["step", "dv", "domega", "dr", "dalpha"];

/// The names of the four noise sources, in stream order.
const SOURCES: [&str; 4] = ["actuator v", "actuator omega", "range", "bearing"];

/// Each step owns a window of `2^32` words of every stream (a normal draw uses a few).
const STEP_WORD_SHIFT: u32 = 32;

/// The ChaCha word position is 68 bits wide, so `2^36` step windows fit in a stream.
const MAX_GAUSSIAN_STEPS: u128 = 1 << (68 - STEP_WORD_SHIFT);

/// The noise of one step of a run.
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize, serde::Deserialize)]
pub struct StepNoise {
    /// Actuator noise on the linear velocity `v`, m/s.
    pub dv: f64,
    /// Actuator noise on the angular velocity `omega`, rad/s.
    pub domega: f64,
    /// Sensor noise on the range, m.
    pub dr: f64,
    /// Sensor noise on the bearing, rad.
    pub dalpha: f64,
}

impl StepNoise {
    /// No noise at all.
    pub const ZERO: StepNoise = StepNoise {
        dv: 0.0,
        domega: 0.0,
        dr: 0.0,
        dalpha: 0.0,
    };

    /// The actuator noise `[dv, domega]`, added to the commanded control `[v, omega]`.
    pub fn actuator(&self) -> [f64; 2] {
        [self.dv, self.domega]
    }

    /// The sensor noise `[dr, dalpha]`, added to the measurement `[range, bearing]`.
    pub fn sensor(&self) -> [f64; 2] {
        [self.dr, self.dalpha]
    }
}

/// What can go wrong while making, reading, writing or replaying noise.
#[derive(Debug, thiserror::Error)]
pub enum NoiseError {
    /// A standard deviation is negative, NaN or infinite.
    #[error("{name} noise: the standard deviation must be finite and not negative, got {value}")]
    InvalidStd {
        /// Which noise source (`actuator v`, `actuator omega`, `range`, `bearing`).
        name: &'static str,
        /// The rejected value.
        value: f64,
    },
    /// A file could not be read or written.
    #[error("{}: {source}", .path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The operating system's error.
        source: std::io::Error,
    },
    /// A noise CSV file is malformed.
    #[error("{}line {line}{}: {reason}", path_prefix(.path), column_suffix(.column))]
    Csv {
        /// The file, when the text came from one.
        path: Option<PathBuf>,
        /// The line, from 1 (the header is line 1).
        line: usize,
        /// The column, from 1, and its name, when the problem is in one value.
        column: Option<(usize, &'static str)>,
        /// What is wrong.
        reason: String,
    },
    /// A replay has no row for a step the run needs.
    #[error(
        "the noise replay has no row for step {step}: it holds {len} rows, so the run can \
         last at most {len} steps"
    )]
    ReplayTooShort {
        /// The step that was asked for.
        step: usize,
        /// How many rows the replay holds.
        len: usize,
    },
    /// A step beyond the range of the Gaussian streams (2^36 steps) was asked for.
    #[error("step {step} is beyond the 2^36 steps the seeded noise streams can serve")]
    StepOutOfRange {
        /// The step that was asked for.
        step: usize,
    },
}

fn path_prefix(path: &Option<PathBuf>) -> String {
    match path {
        Some(p) => format!("{}: ", p.display()),
        None => String::new(),
    }
}

fn column_suffix(column: &Option<(usize, &'static str)>) -> String {
    match column {
        Some((index, name)) => format!(", column {index} ({name})"),
        None => String::new(),
    }
}

/// Zero-mean Gaussian actuator and sensor noise from four seeded ChaCha8 streams.
///
/// Stream `i` (0: actuator `v`, 1: actuator `omega`, 2: range, 3: bearing) is
/// `ChaCha8Rng::seed_from_u64(seed)` with `set_stream(i)`; step `k` reads its draw from word
/// position `k * 2^32` of each stream, so [`GaussianNoise::sample`] is a pure function of the
/// seed and the step.
#[derive(Debug, Clone)]
pub struct GaussianNoise {
    actuator_std: [f64; 2],
    sensor_std: [f64; 2],
    seed: u64,
    streams: Box<[ChaCha8Rng; 4]>,
    normals: [Normal<f64>; 4],
}

impl GaussianNoise {
    /// Noise with standard deviations `actuator_std = [v, omega]` and
    /// `sensor_std = [range, bearing]` (each finite and `>= 0`; zero means no noise on that
    /// source), drawn from streams seeded by `seed`.
    pub fn new(
        actuator_std: [f64; 2],
        sensor_std: [f64; 2],
        seed: u64,
    ) -> Result<Self, NoiseError> {
        let stds = [
            actuator_std[0],
            actuator_std[1],
            sensor_std[0],
            sensor_std[1],
        ];
        let mut normals = [Normal::new(0.0, 0.0).expect("zero std is valid"); 4];
        for (i, &std) in stds.iter().enumerate() {
            if !std.is_finite() || std < 0.0 {
                return Err(NoiseError::InvalidStd {
                    name: SOURCES[i],
                    value: std,
                });
            }
            normals[i] = Normal::new(0.0, std).map_err(|_| NoiseError::InvalidStd {
                name: SOURCES[i],
                value: std,
            })?;
        }
        let streams = Box::new(std::array::from_fn(|i| {
            let mut rng = ChaCha8Rng::seed_from_u64(seed);
            rng.set_stream(i as u64);
            rng
        }));
        Ok(Self {
            actuator_std,
            sensor_std,
            seed,
            streams,
            normals,
        })
    }

    /// The actuator standard deviations `[v, omega]`.
    pub fn actuator_std(&self) -> [f64; 2] {
        self.actuator_std
    }

    /// The sensor standard deviations `[range, bearing]`.
    pub fn sensor_std(&self) -> [f64; 2] {
        self.sensor_std
    }

    /// The seed.
    pub fn seed(&self) -> u64 {
        self.seed
    }

    /// The noise of step `step`: the same numbers for the same seed and step, whatever was
    /// sampled before.
    pub fn sample(&mut self, step: usize) -> Result<StepNoise, NoiseError> {
        if step as u128 >= MAX_GAUSSIAN_STEPS {
            return Err(NoiseError::StepOutOfRange { step });
        }
        let position = (step as u128) << STEP_WORD_SHIFT;
        let mut draw = |i: usize| {
            let rng = &mut self.streams[i];
            rng.set_word_pos(position);
            self.normals[i].sample(rng)
        };
        Ok(StepNoise {
            dv: draw(0),
            domega: draw(1),
            dr: draw(2),
            dalpha: draw(3),
        })
    }
}

/// Where a run's noise comes from.
#[derive(Debug, Clone)]
pub enum NoiseSource {
    /// Seeded Gaussian noise.
    Gaussian(GaussianNoise),
    /// A recorded sequence: row `k` is the noise of step `k`.
    Replay(Vec<StepNoise>),
}

impl NoiseSource {
    /// Seeded Gaussian noise; see [`GaussianNoise::new`].
    pub fn gaussian(
        actuator_std: [f64; 2],
        sensor_std: [f64; 2],
        seed: u64,
    ) -> Result<Self, NoiseError> {
        GaussianNoise::new(actuator_std, sensor_std, seed).map(NoiseSource::Gaussian)
    }

    /// A replay of the noise CSV file at `path` (see [`read_csv`]).
    pub fn replay_file(path: impl AsRef<Path>) -> Result<Self, NoiseError> {
        read_csv(path).map(NoiseSource::Replay)
    }

    /// The noise of step `step`. A replay without a row for `step` returns
    /// [`NoiseError::ReplayTooShort`].
    pub fn sample(&mut self, step: usize) -> Result<StepNoise, NoiseError> {
        match self {
            NoiseSource::Gaussian(g) => g.sample(step),
            NoiseSource::Replay(rows) => {
                rows.get(step).copied().ok_or(NoiseError::ReplayTooShort {
                    step,
                    len: rows.len(),
                })
            }
        }
    }

    /// How many steps the source can serve: `None` for Gaussian noise (practically
    /// unlimited), the number of rows for a replay.
    pub fn available_steps(&self) -> Option<usize> {
        match self {
            NoiseSource::Gaussian(_) => None,
            NoiseSource::Replay(rows) => Some(rows.len()),
        }
    }
}

/// Parses noise CSV text: exactly the header [`CSV_HEADER`], then one row per step, steps
/// `0, 1, 2, ...` in order, every value present and finite. Blank lines are ignored; a
/// trailing `\r` (Windows line ends) and spaces around values are accepted.
pub fn parse_csv(text: &str) -> Result<Vec<StepNoise>, NoiseError> {
    parse_csv_from(text, None)
}

/// Reads and parses the noise CSV file at `path` (see [`parse_csv`]); errors name the file.
pub fn read_csv(path: impl AsRef<Path>) -> Result<Vec<StepNoise>, NoiseError> {
    let path = path.as_ref();
    let bytes = std::fs::read(path).map_err(|source| NoiseError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    let text = match String::from_utf8(bytes) {
        Ok(text) => text,
        Err(e) => {
            let valid = &e.as_bytes()[..e.utf8_error().valid_up_to()];
            let line = 1 + valid.iter().filter(|&&b| b == b'\n').count();
            return Err(NoiseError::Csv {
                path: Some(path.to_path_buf()),
                line,
                column: None,
                reason: "not valid UTF-8 text".into(),
            });
        }
    };
    parse_csv_from(&text, Some(path))
}

fn parse_csv_from(text: &str, path: Option<&Path>) -> Result<Vec<StepNoise>, NoiseError> {
    let error = |line: usize, column: Option<usize>, reason: String| NoiseError::Csv {
        path: path.map(Path::to_path_buf),
        line,
        column: column.map(|c| (c + 1, COLUMNS[c])),
        reason,
    };
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);
    let mut lines = text
        .split('\n')
        .enumerate()
        .map(|(i, l)| (i + 1, l.strip_suffix('\r').unwrap_or(l)));

    let (header_line, header) = loop {
        match lines.next() {
            Some((_, l)) if l.trim().is_empty() => continue,
            Some(found) => break found,
            None => {
                return Err(error(
                    1,
                    None,
                    format!("the file is empty; expected the header {CSV_HEADER}"),
                ))
            }
        }
    };
    let names: Vec<&str> = header.split(',').map(str::trim).collect();
    if names != COLUMNS {
        let mismatch = (0..COLUMNS.len()).find(|&c| names.get(c) != Some(&COLUMNS[c]));
        let reason = match mismatch {
            Some(c) => format!(
                "wrong header {:?} (found {:?} here); the header must be exactly {CSV_HEADER}",
                header.trim(),
                names.get(c).copied().unwrap_or("")
            ),
            None => format!(
                "wrong header {:?} ({} columns); the header must be exactly {CSV_HEADER}",
                header.trim(),
                names.len()
            ),
        };
        return Err(error(header_line, mismatch, reason));
    }

    let mut rows = Vec::new();
    for (line, content) in lines {
        if content.trim().is_empty() {
            continue;
        }
        let fields: Vec<&str> = content.split(',').map(str::trim).collect();
        if fields.len() != COLUMNS.len() {
            return Err(error(
                line,
                None,
                format!(
                    "expected {} values ({CSV_HEADER}), found {}",
                    COLUMNS.len(),
                    fields.len()
                ),
            ));
        }
        for (c, field) in fields.iter().enumerate() {
            if field.is_empty() {
                return Err(error(line, Some(c), "missing value".into()));
            }
        }
        let expected = rows.len();
        let step: usize = fields[0]
            .parse()
            .map_err(|_| error(line, Some(0), format!("not a step number: {:?}", fields[0])))?;
        if step != expected {
            return Err(error(
                line,
                Some(0),
                format!(
                    "expected step {expected}, found {step} (steps must be 0, 1, 2, ... in order)"
                ),
            ));
        }
        let mut values = [0.0; 4];
        for (i, value) in values.iter_mut().enumerate() {
            let field = fields[i + 1];
            let v: f64 = field
                .parse()
                .map_err(|_| error(line, Some(i + 1), format!("not a number: {field:?}")))?;
            if !v.is_finite() {
                return Err(error(
                    line,
                    Some(i + 1),
                    format!("must be finite, got {field:?}"),
                ));
            }
            *value = v;
        }
        rows.push(StepNoise {
            dv: values[0],
            domega: values[1],
            dr: values[2],
            dalpha: values[3],
        });
    }
    if rows.is_empty() {
        return Err(error(
            header_line,
            None,
            "the file has a header but no rows; expected one row per step".into(),
        ));
    }
    Ok(rows)
}

/// The noise sequence as CSV text: the header, then row `k` for step `k`. Values are printed
/// with Rust's shortest round-trip formatting, so [`parse_csv`] reads them back bit-exactly.
pub fn to_csv_string(noise: &[StepNoise]) -> String {
    let mut out = String::with_capacity(32 + noise.len() * 96);
    out.push_str(CSV_HEADER);
    out.push('\n');
    for (k, n) in noise.iter().enumerate() {
        // Writing to a String cannot fail.
        let _ = writeln!(out, "{k},{},{},{},{}", n.dv, n.domega, n.dr, n.dalpha);
    }
    out
}

/// Writes the noise sequence as CSV (see [`to_csv_string`]) to `writer`.
pub fn write_csv<W: Write>(mut writer: W, noise: &[StepNoise]) -> std::io::Result<()> {
    writer.write_all(to_csv_string(noise).as_bytes())?;
    writer.flush()
}

/// Writes the noise sequence as a CSV file at `path`, atomically: the text goes to a
/// temporary file beside it that is renamed into place only once complete.
pub fn write_csv_file(path: impl AsRef<Path>, noise: &[StepNoise]) -> Result<(), NoiseError> {
    let path = path.as_ref();
    let io = |source| NoiseError::Io {
        path: path.to_path_buf(),
        source,
    };
    let mut tmp_name = path
        .file_name()
        .map(|n| n.to_os_string())
        .unwrap_or_default();
    tmp_name.push(format!(".partial-{}", std::process::id()));
    let tmp = path.with_file_name(tmp_name);
    let result = (|| {
        let mut file = std::fs::File::create(&tmp)?;
        write_csv(&mut file, noise)?;
        file.sync_all()?;
        std::fs::rename(&tmp, path)
    })();
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result.map_err(io)
}

#[cfg(test)]
mod tests {
    use super::*;

    const ACT: [f64; 2] = [0.001, 0.026_179_938_779_914_94];
    const SEN: [f64; 2] = [0.1, 0.034_906_585_039_886_59];

    fn draws(source: &mut NoiseSource, n: usize) -> Vec<StepNoise> {
        (0..n).map(|k| source.sample(k).unwrap()).collect()
    }

    fn std_dev(values: &[f64]) -> f64 {
        let n = values.len() as f64;
        let mean = values.iter().sum::<f64>() / n;
        (values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt()
    }

    fn correlation(a: &[f64], b: &[f64]) -> f64 {
        let n = a.len() as f64;
        let (ma, mb) = (a.iter().sum::<f64>() / n, b.iter().sum::<f64>() / n);
        let cov: f64 = a.iter().zip(b).map(|(x, y)| (x - ma) * (y - mb)).sum();
        let va: f64 = a.iter().map(|x| (x - ma).powi(2)).sum();
        let vb: f64 = b.iter().map(|y| (y - mb).powi(2)).sum();
        cov / (va * vb).sqrt()
    }

    fn bits(n: &StepNoise) -> [u64; 4] {
        [
            n.dv.to_bits(),
            n.domega.to_bits(),
            n.dr.to_bits(),
            n.dalpha.to_bits(),
        ]
    }

    #[test]
    fn same_seed_gives_the_same_numbers_bit_for_bit() {
        let mut a = NoiseSource::gaussian(ACT, SEN, 42).unwrap();
        let mut b = NoiseSource::gaussian(ACT, SEN, 42).unwrap();
        let (da, db) = (draws(&mut a, 500), draws(&mut b, 500));
        for (x, y) in da.iter().zip(&db) {
            assert_eq!(bits(x), bits(y));
        }
    }

    #[test]
    fn different_seeds_differ() {
        let mut a = NoiseSource::gaussian(ACT, SEN, 1).unwrap();
        let mut b = NoiseSource::gaussian(ACT, SEN, 2).unwrap();
        let (da, db) = (draws(&mut a, 100), draws(&mut b, 100));
        assert!(da
            .iter()
            .zip(&db)
            .all(|(x, y)| x.dv != y.dv && x.dr != y.dr));
    }

    #[test]
    fn a_step_does_not_depend_on_what_was_sampled_before() {
        let mut a = NoiseSource::gaussian(ACT, SEN, 9).unwrap();
        let in_order = draws(&mut a, 50);
        let mut b = NoiseSource::gaussian(ACT, SEN, 9).unwrap();
        for k in (0..50).rev() {
            assert_eq!(bits(&b.sample(k).unwrap()), bits(&in_order[k]));
        }
        assert_eq!(bits(&b.sample(17).unwrap()), bits(&in_order[17]));
    }

    #[test]
    fn streams_are_independent_of_each_other() {
        // With the same std on all four sources, equal streams would give equal numbers.
        let mut s = NoiseSource::gaussian([1.0, 1.0], [1.0, 1.0], 5).unwrap();
        let d = draws(&mut s, 20_000);
        let cols: [Vec<f64>; 4] = [
            d.iter().map(|n| n.dv).collect(),
            d.iter().map(|n| n.domega).collect(),
            d.iter().map(|n| n.dr).collect(),
            d.iter().map(|n| n.dalpha).collect(),
        ];
        for i in 0..4 {
            for j in i + 1..4 {
                assert!(cols[i].iter().zip(&cols[j]).all(|(a, b)| a != b));
                let r = correlation(&cols[i], &cols[j]);
                assert!(r.abs() < 0.05, "streams {i} and {j} correlate: {r}");
            }
        }
        // Successive steps of one stream are uncorrelated too.
        let lag = correlation(&cols[0][..19_999], &cols[0][1..]);
        assert!(lag.abs() < 0.05, "lag-1 correlation {lag}");
    }

    #[test]
    fn sample_std_matches_the_setting() {
        let mut s = NoiseSource::gaussian(ACT, SEN, 2024).unwrap();
        let d = draws(&mut s, 20_000);
        let stds = [ACT[0], ACT[1], SEN[0], SEN[1]];
        let cols: [Vec<f64>; 4] = [
            d.iter().map(|n| n.dv).collect(),
            d.iter().map(|n| n.domega).collect(),
            d.iter().map(|n| n.dr).collect(),
            d.iter().map(|n| n.dalpha).collect(),
        ];
        for (col, &want) in cols.iter().zip(&stds) {
            let got = std_dev(col);
            assert!((got / want - 1.0).abs() < 0.03, "std {got}, want {want}");
            let mean = col.iter().sum::<f64>() / col.len() as f64;
            assert!(mean.abs() < 0.03 * want, "mean {mean} for std {want}");
        }
    }

    #[test]
    fn zero_std_gives_zero_noise_and_bad_std_is_rejected() {
        let mut s = NoiseSource::gaussian([0.0, 0.0], [0.0, 0.0], 3).unwrap();
        let n = s.sample(10).unwrap();
        assert_eq!(n.actuator(), [0.0, 0.0]);
        assert_eq!(n.sensor(), [0.0, 0.0]);
        for bad in [-0.1, f64::NAN, f64::INFINITY] {
            let err = NoiseSource::gaussian(ACT, [0.1, bad], 3).unwrap_err();
            assert!(err.to_string().starts_with("bearing noise"), "{err}");
        }
    }

    #[test]
    fn gaussian_rejects_steps_beyond_the_stream() {
        let mut s = NoiseSource::gaussian(ACT, SEN, 3).unwrap();
        assert!(s.sample((1usize << 36) - 1).is_ok());
        assert!(matches!(
            s.sample(1usize << 36),
            Err(NoiseError::StepOutOfRange { .. })
        ));
    }

    #[test]
    fn csv_round_trip_is_bit_exact() {
        let mut s = NoiseSource::gaussian(ACT, SEN, 77).unwrap();
        let mut seq = draws(&mut s, 300);
        // Awkward values: extremes, subnormals, negative zero.
        seq.push(StepNoise {
            dv: f64::MAX,
            domega: f64::MIN_POSITIVE,
            dr: -0.0,
            dalpha: 5e-324,
        });
        seq.push(StepNoise {
            dv: 1e-300,
            domega: -1e300,
            dr: 0.1 + 0.2,
            dalpha: std::f64::consts::PI,
        });
        let text = to_csv_string(&seq);
        assert!(text.starts_with("step,dv,domega,dr,dalpha\n0,"));
        let back = parse_csv(&text).unwrap();
        assert_eq!(back.len(), seq.len());
        for (a, b) in seq.iter().zip(&back) {
            assert_eq!(bits(a), bits(b));
        }
        let mut buf = Vec::new();
        write_csv(&mut buf, &seq).unwrap();
        assert_eq!(String::from_utf8(buf).unwrap(), text);
    }

    #[test]
    fn random_bit_patterns_round_trip_through_csv() {
        use rand_chacha::rand_core::Rng;
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let mut finite = || loop {
            let v = f64::from_bits(rng.next_u64());
            if v.is_finite() {
                break v;
            }
        };
        let seq: Vec<StepNoise> = (0..5000)
            .map(|_| StepNoise {
                dv: finite(),
                domega: finite(),
                dr: finite(),
                dalpha: finite(),
            })
            .collect();
        let back = parse_csv(&to_csv_string(&seq)).unwrap();
        for (a, b) in seq.iter().zip(&back) {
            assert_eq!(bits(a), bits(b));
        }
    }

    #[test]
    fn csv_file_round_trip_and_replay() {
        let dir = std::env::temp_dir().join(format!("recede-noise-test-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("noise.csv");
        let mut s = NoiseSource::gaussian(ACT, SEN, 8).unwrap();
        let seq = draws(&mut s, 20);
        write_csv_file(&path, &seq).unwrap();
        let names: Vec<_> = std::fs::read_dir(&dir)
            .unwrap()
            .map(|e| e.unwrap().file_name())
            .collect();
        assert_eq!(
            names,
            vec![std::ffi::OsString::from("noise.csv")],
            "no temporary file left"
        );
        let mut replay = NoiseSource::replay_file(&path).unwrap();
        assert_eq!(replay.available_steps(), Some(20));
        for (k, n) in seq.iter().enumerate() {
            assert_eq!(bits(&replay.sample(k).unwrap()), bits(n));
        }
        let err = replay.sample(20).unwrap_err();
        assert!(matches!(
            err,
            NoiseError::ReplayTooShort { step: 20, len: 20 }
        ));
        assert!(err.to_string().contains("no row for step 20"), "{err}");
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn csv_accepts_crlf_bom_spaces_and_blank_lines() {
        let text = "\u{feff}step,dv,domega,dr,dalpha\r\n0, 1.5 ,-2,3e-3,4\r\n\r\n1,0,0,0,0\r\n\r\n";
        let rows = parse_csv(text).unwrap();
        assert_eq!(rows.len(), 2);
        assert_eq!(
            rows[0],
            StepNoise {
                dv: 1.5,
                domega: -2.0,
                dr: 0.003,
                dalpha: 4.0
            }
        );
    }

    fn csv_error(text: &str) -> String {
        parse_csv(text).unwrap_err().to_string()
    }

    #[test]
    fn csv_rejects_a_wrong_header() {
        let msg = csv_error("step,dv,domega,range,dalpha\n0,0,0,0,0\n");
        assert!(
            msg.starts_with("line 1, column 4 (dr): wrong header"),
            "{msg}"
        );
        assert!(msg.contains("step,dv,domega,dr,dalpha"), "{msg}");
        let msg = csv_error("step,dv,domega,dr,dalpha,extra\n");
        assert!(msg.starts_with("line 1: wrong header"), "{msg}");
        let msg = csv_error("0,0,0,0,0\n");
        assert!(
            msg.starts_with("line 1, column 1 (step): wrong header"),
            "{msg}"
        );
    }

    #[test]
    fn csv_rejects_an_empty_file_and_a_file_without_rows() {
        assert!(csv_error("").contains("empty"));
        assert!(csv_error("\n\n").contains("empty"));
        let msg = csv_error("step,dv,domega,dr,dalpha\n");
        assert!(
            msg.starts_with("line 1: the file has a header but no rows"),
            "{msg}"
        );
    }

    #[test]
    fn csv_rejects_a_missing_value() {
        let msg = csv_error("step,dv,domega,dr,dalpha\n0,0,0,0,0\n1,0,,0,0\n");
        assert_eq!(msg, "line 3, column 3 (domega): missing value");
        let msg = csv_error("step,dv,domega,dr,dalpha\n0,0,0,0\n");
        assert!(msg.starts_with("line 2: expected 5 values"), "{msg}");
        let msg = csv_error("step,dv,domega,dr,dalpha\n0,0,0,0,0,0\n");
        assert!(msg.contains("found 6"), "{msg}");
    }

    #[test]
    fn csv_rejects_non_numeric_and_non_finite_values() {
        let msg = csv_error("step,dv,domega,dr,dalpha\n0,0,0,abc,0\n");
        assert_eq!(msg, "line 2, column 4 (dr): not a number: \"abc\"");
        for bad in ["NaN", "nan", "inf", "-infinity"] {
            let msg = csv_error(&format!("step,dv,domega,dr,dalpha\n0,0,0,0,{bad}\n"));
            assert_eq!(
                msg,
                format!("line 2, column 5 (dalpha): must be finite, got {bad:?}")
            );
        }
        let msg = csv_error("step,dv,domega,dr,dalpha\n0.5,0,0,0,0\n");
        assert_eq!(msg, "line 2, column 1 (step): not a step number: \"0.5\"");
        let msg = csv_error("step,dv,domega,dr,dalpha\n-1,0,0,0,0\n");
        assert!(msg.contains("not a step number"), "{msg}");
    }

    #[test]
    fn csv_rejects_out_of_order_steps() {
        let msg = csv_error("step,dv,domega,dr,dalpha\n0,0,0,0,0\n2,0,0,0,0\n");
        assert!(
            msg.starts_with("line 3, column 1 (step): expected step 1, found 2"),
            "{msg}"
        );
        let msg = csv_error("step,dv,domega,dr,dalpha\n1,0,0,0,0\n");
        assert!(msg.contains("expected step 0, found 1"), "{msg}");
        let msg = csv_error("step,dv,domega,dr,dalpha\n0,0,0,0,0\n0,0,0,0,0\n");
        assert!(msg.contains("expected step 1, found 0"), "{msg}");
    }

    #[test]
    fn csv_file_errors_name_the_file() {
        let dir = std::env::temp_dir().join(format!("recede-noise-bad-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("bad.csv");
        std::fs::write(&path, "step,dv,domega,dr,dalpha\n0,0,x,0,0\n").unwrap();
        let msg = read_csv(&path).unwrap_err().to_string();
        assert!(
            msg.starts_with(&format!("{}: line 2, column 3 (domega)", path.display())),
            "{msg}"
        );
        std::fs::write(&path, b"step,dv,domega,dr,dalpha\n0,0,\xff,0,0\n").unwrap();
        let msg = read_csv(&path).unwrap_err().to_string();
        assert!(msg.contains("line 2: not valid UTF-8"), "{msg}");
        let missing = dir.join("missing.csv");
        let err = read_csv(&missing).unwrap_err();
        assert!(matches!(err, NoiseError::Io { .. }));
        assert!(err.to_string().contains("missing.csv"));
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn a_short_replay_errors_at_the_missing_step() {
        let mut r = NoiseSource::Replay(vec![StepNoise::ZERO; 3]);
        assert!(r.sample(2).is_ok());
        let err = r.sample(3).unwrap_err();
        assert_eq!(
            err.to_string(),
            "the noise replay has no row for step 3: it holds 3 rows, so the run can last at most 3 steps"
        );
        let mut empty = NoiseSource::Replay(Vec::new());
        assert!(empty.sample(0).is_err());
    }
}
