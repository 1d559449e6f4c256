//! The noise CSV file: `step,<channels>`, then one row per step, read and written with the
//! `csv` crate.

use super::{NoiseChannels, NoiseError, StepNoise};
use std::io::Write;
use std::path::Path;

/// Parses noise CSV text with the columns of `channels`: exactly the header
/// [`NoiseChannels::header`], then one row per step, steps `0, 1, 2, ...` in order, every
/// value present and finite. With start columns (`channels.start`, then
/// `channels.start_sensor`), the header may also lack the `y0_` columns (a file recorded
/// before the first measurement was noisy: it replays with a noise-free `y_0`), or every
/// start column (a file recorded without a start draw: the truth starts at `start`); the
/// start columns present hold a value on step 0's row and are empty on every later row. On
/// step 0's row either group (the `start_` draw, the `y0_` noise) may also be left empty as
/// a whole: not recorded, as [`write_csv`] writes a run that had none.
/// Blank lines are ignored; Windows line ends, a byte-order mark and spaces around values
/// are accepted.
pub fn parse_csv(text: &str, channels: &NoiseChannels) -> Result<Vec<StepNoise>, NoiseError> {
    parse_csv_from(text, channels, None)
}

/// Reads and parses the noise CSV file at `path` (see [`parse_csv`]); errors name the file.
pub fn read_csv(
    path: impl AsRef<Path>,
    channels: &NoiseChannels,
) -> Result<Vec<StepNoise>, NoiseError> {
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
    parse_csv_from(&text, channels, Some(path))
}

/// What a column of the noise file holds.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Column {
    /// The step number.
    Step,
    /// An actuator channel.
    Actuator,
    /// A sensor channel (the noise of the measurement after the step's control).
    Sensor,
    /// Step 0's draw of one start group.
    Start(StartGroup),
}

/// The two groups recorded on step 0's row only.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum StartGroup {
    /// The truth's first state around `start` (`start_<state>` columns).
    Draw = 0,
    /// The noise of the first measurement `y_0` (`y0_<channel>` columns).
    FirstMeasurement = 1,
}

fn parse_csv_from(
    text: &str,
    channels: &NoiseChannels,
    path: Option<&Path>,
) -> Result<Vec<StepNoise>, NoiseError> {
    let all_columns = channels.columns();
    let mut columns = all_columns.clone();
    let header_text = channels.header();
    let error = |line: usize, column: Option<usize>, reason: String| NoiseError::Csv {
        path: path.map(Path::to_path_buf),
        line,
        column: column.map(|c| (c + 1, all_columns[c].to_string())),
        reason,
    };
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);
    let mut reader = csv::ReaderBuilder::new()
        .has_headers(false)
        .flexible(true)
        .trim(csv::Trim::All)
        .from_reader(text.as_bytes());
    let mut records = reader.records().filter_map(|r| match r {
        // A line of spaces only is blank too.
        Ok(rec) if rec.len() == 1 && rec[0].is_empty() => None,
        other => Some(other),
    });
    let line_of = |rec: &csv::StringRecord| rec.position().map_or(1, |p| p.line() as usize);
    let csv_error = |e: csv::Error| {
        let line = e.position().map_or(1, |p| p.line() as usize);
        error(line, None, e.to_string())
    };

    let header = match records.next() {
        None => {
            return Err(error(
                1,
                None,
                format!("the file is empty; expected the header {header_text}"),
            ))
        }
        Some(r) => r.map_err(csv_error)?,
    };
    let header_line = line_of(&header);
    let names: Vec<&str> = header.iter().collect();
    let without_start = columns.len() - channels.start.len() - channels.start_sensor.len();
    let without_start_sensor = columns.len() - channels.start_sensor.len();
    if !channels.start.is_empty() && names == columns[..without_start] {
        columns.truncate(without_start);
    } else if !channels.start_sensor.is_empty() && names == columns[..without_start_sensor] {
        columns.truncate(without_start_sensor);
    }
    if names != columns {
        let mismatch = (0..columns.len()).find(|&c| names.get(c) != Some(&columns[c]));
        let shown = names.join(",");
        let reason = match mismatch {
            Some(c) => format!(
                "wrong header {shown:?} (found {:?} here); the header must be exactly \
                 {header_text}",
                names.get(c).copied().unwrap_or("")
            ),
            None => format!(
                "wrong header {shown:?} ({} columns); the header must be exactly {header_text}",
                names.len()
            ),
        };
        return Err(error(header_line, mismatch, reason));
    }

    // What each column of this file holds, in the header's order.
    let roles: Vec<Column> = std::iter::once(Column::Step)
        .chain(channels.actuator.iter().map(|_| Column::Actuator))
        .chain(channels.sensor.iter().map(|_| Column::Sensor))
        .chain(
            channels
                .start
                .iter()
                .map(|_| Column::Start(StartGroup::Draw)),
        )
        .chain(
            channels
                .start_sensor
                .iter()
                .map(|_| Column::Start(StartGroup::FirstMeasurement)),
        )
        .take(columns.len())
        .collect();
    let mut rows: Vec<StepNoise> = Vec::new();
    for record in records {
        let record = record.map_err(csv_error)?;
        let line = line_of(&record);
        if record.len() != columns.len() {
            return Err(error(
                line,
                None,
                format!(
                    "expected {} values ({header_text}), found {}",
                    columns.len(),
                    record.len()
                ),
            ));
        }
        let expected = rows.len();
        // Step 0's start groups (the draw, the first measurement's noise) are each either
        // complete or empty as a whole: empty is a run that had none, e.g. the replay of a
        // file without it.
        let recorded = |group: StartGroup| {
            expected == 0
                && roles
                    .iter()
                    .zip(record.iter())
                    .any(|(&r, field)| r == Column::Start(group) && !field.is_empty())
        };
        let recorded = [
            recorded(StartGroup::Draw),
            recorded(StartGroup::FirstMeasurement),
        ];
        // First every value that must be there is, and none that must not.
        for (c, (&role, field)) in roles.iter().zip(record.iter()).enumerate() {
            match role {
                Column::Start(_) if expected > 0 && !field.is_empty() => {
                    return Err(error(
                        line,
                        Some(c),
                        format!(
                            "the start draw belongs on step 0's row only; leave it empty \
                             here, got {field:?}"
                        ),
                    ));
                }
                Column::Start(_) if expected > 0 => {}
                Column::Start(group) if !recorded[group as usize] => {}
                _ if field.is_empty() => {
                    return Err(error(line, Some(c), "missing value".into()));
                }
                _ => {}
            }
        }
        let step: usize = record[0].parse().map_err(|_| {
            error(
                line,
                Some(0),
                format!("not a step number: {:?}", &record[0]),
            )
        })?;
        if step != expected {
            return Err(error(
                line,
                Some(0),
                format!(
                    "expected step {expected}, found {step} (steps must be 0, 1, 2, ... in order)"
                ),
            ));
        }
        let mut row = StepNoise::default();
        for (c, (&role, field)) in roles.iter().zip(record.iter()).enumerate() {
            let target = match role {
                Column::Step => continue,
                // Only start columns left empty on purpose get here empty (checked above).
                _ if field.is_empty() => continue,
                Column::Actuator => &mut row.actuator,
                Column::Sensor => &mut row.sensor,
                Column::Start(StartGroup::Draw) => &mut row.start,
                Column::Start(StartGroup::FirstMeasurement) => &mut row.start_sensor,
            };
            let v: f64 = field
                .parse()
                .map_err(|_| error(line, Some(c), format!("not a number: {field:?}")))?;
            if !v.is_finite() {
                return Err(error(
                    line,
                    Some(c),
                    format!("must be finite, got {field:?}"),
                ));
            }
            target.push(v);
        }
        rows.push(row);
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

/// Writes the noise sequence as CSV with the columns of `channels` to `writer`: the header,
/// then row `k` for step `k`. Values are printed with Rust's shortest round-trip
/// formatting, so [`parse_csv`] reads them back bit-exactly.
pub fn write_csv<W: Write>(
    writer: W,
    channels: &NoiseChannels,
    noise: &[StepNoise],
) -> std::io::Result<()> {
    let mut w = csv::WriterBuilder::new()
        .terminator(csv::Terminator::Any(b'\n'))
        .from_writer(writer);
    let into_io = |e: csv::Error| std::io::Error::other(e.to_string());
    w.write_record(channels.columns()).map_err(into_io)?;
    let mut fields: Vec<String> = Vec::new();
    for (k, n) in noise.iter().enumerate() {
        fields.clear();
        fields.push(k.to_string());
        fields.extend(n.actuator.iter().chain(&n.sensor).map(f64::to_string));
        for (values, names) in [
            (&n.start, &channels.start),
            (&n.start_sensor, &channels.start_sensor),
        ] {
            if k == 0 && values.len() == names.len() {
                fields.extend(values.iter().map(f64::to_string));
            } else {
                fields.extend(std::iter::repeat_n(String::new(), names.len()));
            }
        }
        w.write_record(&fields).map_err(into_io)?;
    }
    w.flush()
}

/// The noise sequence as CSV text (see [`write_csv`]).
pub fn to_csv_string(channels: &NoiseChannels, noise: &[StepNoise]) -> String {
    let mut buf = Vec::with_capacity(32 + noise.len() * 96);
    // Writing to memory cannot fail, and the text is UTF-8.
    let _ = write_csv(&mut buf, channels, noise);
    String::from_utf8(buf).unwrap_or_default()
}

/// Writes the noise sequence as a CSV file at `path`, atomically: the text goes to a
/// temporary file beside it that is renamed into place only once complete.
pub fn write_csv_file(
    path: impl AsRef<Path>,
    channels: &NoiseChannels,
    noise: &[StepNoise],
) -> Result<(), NoiseError> {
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
        write_csv(&mut file, channels, noise)?;
        file.sync_all()?;
        std::fs::rename(&tmp, path)
    })();
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result.map_err(io)
}
