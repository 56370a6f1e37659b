//! The trajectory file of `jog stream`: parsing, checking against the daemon's joints, and sampling at a
//! cycle's time. Pure: it is handed the file's text and the daemon's info, and does no I/O.
//!
//! # The format (CSV)
//! ```text
//! t,wrist
//! 0.0,0.0
//! 0.5,0.1
//! 1.0,0.1
//! ```
//! - The header: `t`, then one column per joint, each named as `--joint` names it: by its configured name,
//!   else by its index (`t,0`); a name wins over an index. A joint appears at most once.
//! - Each row: `t` in seconds, strictly increasing, then one position per joint in rad (joint side). Playback
//!   starts at the first row's `t`, whatever its value. Blank lines and lines starting with `#` are skipped
//!   (they still count for line numbers). Cells may be padded with spaces.
//! - Between rows the position is interpolated linearly to each cycle's time, and the velocity is the
//!   segment's finite difference (constant over a segment; 0 from the last row on). No acceleration is sent.
//!
//! Every error names the line and column (both 1-based) and the value, so the file can be fixed in one go.
//!
//! What it does not do: talk to the daemon, or judge against the joint's state (where it is now); the caller
//! does both ([`super`]).

use rtd_ipc_types::DaemonInfo;

use crate::session::resolve_single;

/// What is wrong at a place in the file.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum Problem {
    /// No header.
    #[error("the file has no header: start it with `t,<joint>,...` (a joint's name or index per column)")]
    NoHeader,
    /// The header's first cell is not `t`.
    #[error("the header's first column is {0:?}, not `t`")]
    FirstNotT(String),
    /// The header names no joint.
    #[error("the header names no joint: `t,<joint name or index>,...`")]
    NoJoints,
    /// A header cell names no joint of the daemon.
    #[error("{0}")]
    UnknownJoint(String),
    /// A joint named twice.
    #[error("joint {0:?} has a column already")]
    DuplicateJoint(String),
    /// The header and no rows.
    #[error("the file has no rows after the header")]
    NoRows,
    /// A row with another number of cells than the header.
    #[error("the row has {found} cells, the header {expected}")]
    Cells {
        /// The header's.
        expected: usize,
        /// This row's.
        found: usize,
    },
    /// A cell that is no finite number.
    #[error("{0:?} is not a finite number")]
    NotANumber(String),
    /// `t` not after the previous row's.
    #[error("t = {t} s is not after the previous row's {previous} s")]
    TimeNotIncreasing {
        /// This row's.
        t: f64,
        /// The previous row's.
        previous: f64,
    },
    /// A position outside the joint's soft limits.
    #[error("position {value} rad is outside joint {joint}'s soft limits [{min}, {max}] rad")]
    OutsideLimits {
        /// The position.
        value: f64,
        /// The joint's name.
        joint: String,
        /// Its lower limit.
        min: f64,
        /// Its upper limit.
        max: f64,
    },
    /// The velocity to reach this row from the previous one exceeds the joint's limit.
    #[error(
        "position {value} rad needs {velocity:.6} rad/s from the previous row, over joint {joint}'s limit of {limit} rad/s"
    )]
    TooFast {
        /// The position.
        value: f64,
        /// The finite difference.
        velocity: f64,
        /// The joint's name.
        joint: String,
        /// Its velocity limit.
        limit: f64,
    },
    /// The first position is not where the joint's setpoint is now.
    #[error(
        "the trajectory starts at {value} rad, {distance:.6} rad from joint {joint}'s setpoint {setpoint} rad \
         (at most {floor} rad, the following-error floor): move there first (`jog move {setpoint} --wait`) or \
         start the file at {setpoint}"
    )]
    FarFromJoint {
        /// The first position.
        value: f64,
        /// |value − setpoint|.
        distance: f64,
        /// The joint's name.
        joint: String,
        /// Its setpoint now.
        setpoint: f64,
        /// The largest step the daemon takes.
        floor: f64,
    },
}

/// A [`Problem`] at line `line`, column `column` (1-based).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("line {line}, column {column}: {problem}")]
pub struct TrajectoryError {
    /// The line, 1-based.
    pub line: usize,
    /// The column, 1-based (1 = `t`).
    pub column: usize,
    /// What is wrong.
    pub problem: Problem,
}

fn at(line: usize, column: usize, problem: Problem) -> TrajectoryError {
    TrajectoryError {
        line,
        column,
        problem,
    }
}

#[derive(Debug, Clone, PartialEq)]
struct Row {
    line: usize,
    t: f64,
    positions: Vec<f64>,
}

/// A parsed trajectory (see the module doc).
#[derive(Debug, Clone, PartialEq)]
pub struct Trajectory {
    header_line: usize,
    columns: Vec<String>,
    rows: Vec<Row>,
}

fn cells(line: &str) -> impl Iterator<Item = &str> {
    line.split(',').map(str::trim)
}

impl Trajectory {
    /// Parses the file's text.
    ///
    /// # Errors
    /// The first [`Problem`] found, with its line and column.
    pub fn parse(text: &str) -> Result<Self, TrajectoryError> {
        let mut lines = text
            .lines()
            .enumerate()
            .map(|(i, l)| (i + 1, l))
            .filter(|(_, l)| !l.trim().is_empty() && !l.trim_start().starts_with('#'));
        let (header_line, header) = lines.next().ok_or(at(1, 1, Problem::NoHeader))?;
        let mut head = cells(header);
        let first = head.next().unwrap_or_default();
        if first != "t" {
            return Err(at(header_line, 1, Problem::FirstNotT(first.to_owned())));
        }
        let columns: Vec<String> = head.map(str::to_owned).collect();
        if columns.is_empty() {
            return Err(at(header_line, 2, Problem::NoJoints));
        }
        let mut rows: Vec<Row> = Vec::new();
        for (line, text) in lines {
            let mut values = Vec::with_capacity(columns.len() + 1);
            for (c, cell) in cells(text).enumerate() {
                let v: f64 = cell
                    .parse()
                    .ok()
                    .filter(|v: &f64| v.is_finite())
                    .ok_or_else(|| at(line, c + 1, Problem::NotANumber(cell.to_owned())))?;
                values.push(v);
            }
            if values.len() != columns.len() + 1 {
                return Err(at(
                    line,
                    values.len().min(columns.len() + 1) + 1,
                    Problem::Cells {
                        expected: columns.len() + 1,
                        found: values.len(),
                    },
                ));
            }
            let t = values[0];
            if let Some(prev) = rows.last()
                && t <= prev.t
            {
                return Err(at(line, 1, Problem::TimeNotIncreasing { t, previous: prev.t }));
            }
            values.remove(0);
            rows.push(Row {
                line,
                t,
                positions: values,
            });
        }
        if rows.is_empty() {
            return Err(at(header_line + 1, 1, Problem::NoRows));
        }
        Ok(Self {
            header_line,
            columns,
            rows,
        })
    }

    /// Resolves each column to a joint of `info` and checks every position against the joint's soft limits
    /// and every segment's velocity against its limit. Returns the joint index of each column.
    ///
    /// # Errors
    /// The first [`Problem`] found (unknown or repeated joint, a position outside the limits, a segment too fast).
    pub fn check(&self, info: &DaemonInfo) -> Result<Vec<u16>, TrajectoryError> {
        let mut joints: Vec<u16> = Vec::with_capacity(self.columns.len());
        for (c, name) in self.columns.iter().enumerate() {
            let j = resolve_single(info, Some(name))
                .map_err(|e| at(self.header_line, c + 2, Problem::UnknownJoint(e.to_string())))?;
            if joints.contains(&j) {
                return Err(at(self.header_line, c + 2, Problem::DuplicateJoint(name.clone())));
            }
            joints.push(j);
        }
        for (c, &j) in joints.iter().enumerate() {
            let limits = &info.joints()[usize::from(j)];
            let joint = limits.name.to_string();
            let mut previous: Option<&Row> = None;
            for row in &self.rows {
                let value = row.positions[c];
                if !(limits.position_min_rad..=limits.position_max_rad).contains(&value) {
                    return Err(at(
                        row.line,
                        c + 2,
                        Problem::OutsideLimits {
                            value,
                            joint,
                            min: limits.position_min_rad,
                            max: limits.position_max_rad,
                        },
                    ));
                }
                if let Some(prev) = previous {
                    let velocity = (value - prev.positions[c]) / (row.t - prev.t);
                    if velocity.abs() > limits.velocity_max_rad_s {
                        return Err(at(
                            row.line,
                            c + 2,
                            Problem::TooFast {
                                value,
                                velocity,
                                joint,
                                limit: limits.velocity_max_rad_s,
                            },
                        ));
                    }
                }
                previous = Some(row);
            }
        }
        Ok(joints)
    }

    /// The joint columns as the header names them.
    pub fn columns(&self) -> &[String] {
        &self.columns
    }

    /// Where the first row is, and its position of column `column`: (line, position).
    pub fn start(&self, column: usize) -> (usize, f64) {
        (self.rows[0].line, self.rows[0].positions[column])
    }

    /// The position of column `column` at the last row.
    pub fn end(&self, column: usize) -> f64 {
        self.rows[self.rows.len() - 1].positions[column]
    }

    /// From the first row's `t` to the last's, s.
    pub fn duration_s(&self) -> f64 {
        self.rows[self.rows.len() - 1].t - self.rows[0].t
    }

    /// A sampler that walks the trajectory forward in time.
    pub fn sampler(&self) -> Sampler<'_> {
        Sampler {
            trajectory: self,
            segment: 0,
        }
    }
}

/// Position and velocity of every column at increasing times ([`Trajectory::sampler`]).
#[derive(Debug)]
pub struct Sampler<'a> {
    trajectory: &'a Trajectory,
    /// The row the current segment starts at.
    segment: usize,
}

impl Sampler<'_> {
    /// Column `column`'s (position rad, velocity rad/s) at `t` s after the first row (times must not
    /// decrease between calls for different `t`; any column at the same `t`).
    pub fn at(&mut self, t: f64, column: usize) -> (f64, f64) {
        let rows = &self.trajectory.rows;
        let t = rows[0].t + t.max(0.0);
        while self.segment + 1 < rows.len() && rows[self.segment + 1].t <= t {
            self.segment += 1;
        }
        let a = &rows[self.segment];
        let Some(b) = rows.get(self.segment + 1) else {
            return (a.positions[column], 0.0);
        };
        let v = (b.positions[column] - a.positions[column]) / (b.t - a.t);
        (a.positions[column] + v * (t - a.t), v)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rtd_ipc_types::FixedStr;

    fn info() -> DaemonInfo {
        let mut info = DaemonInfo::EMPTY;
        info.joint_count = 2;
        for (j, name) in info.joints.iter_mut().zip(["wrist", "elbow"]) {
            j.name = FixedStr::new(name).unwrap();
            j.position_min_rad = -1.0;
            j.position_max_rad = 1.0;
            j.velocity_max_rad_s = 2.0;
        }
        info
    }

    fn err(text: &str) -> TrajectoryError {
        Trajectory::parse(text)
            .and_then(|t| t.check(&info()).map(|_| ()))
            .unwrap_err()
    }

    #[test]
    fn a_good_file_parses_resolves_and_interpolates() {
        let t =
            Trajectory::parse("# a comment\nt, wrist ,1\n0,0,0\n\n0.5,0.5,-0.25\n1.0,0.5,-0.5\n").unwrap();
        assert_eq!(t.check(&info()).unwrap(), vec![0, 1]);
        assert_eq!(t.duration_s(), 1.0);
        let mut s = t.sampler();
        assert_eq!(s.at(0.0, 0), (0.0, 1.0));
        assert_eq!(s.at(0.25, 0), (0.25, 1.0));
        assert_eq!(s.at(0.25, 1), (-0.125, -0.5));
        assert_eq!(s.at(0.75, 0), (0.5, 0.0));
        assert_eq!(s.at(2.0, 1), (-0.5, 0.0));
        assert_eq!((t.start(1), t.end(1)), ((3, 0.0), -0.5));
    }

    #[test]
    fn each_bad_cell_is_named_by_line_and_column() {
        let cases = [
            ("", 1, 1),
            ("x,wrist\n0,0\n", 1, 1),
            ("t\n0\n", 1, 2),
            ("t,wrist\n", 2, 1),
            ("t,wrist\n0,0\n0.1,abc\n", 3, 2),
            ("t,wrist\n0,0\n0.1,inf\n", 3, 2),
            ("t,wrist\n0,0\n0.1\n", 3, 2),
            ("t,wrist\n0,0\n0.1,0,3\n", 3, 3),
            ("t,wrist\n0,0\n0.1,0.1\n0.1,0.1\n", 4, 1),
            ("t,wrist\n0,0\n0.2,0.1\n0.1,0.1\n", 4, 1),
            ("t,wrist,shoulder\n0,0,0\n", 1, 3),
            ("t,wrist,0\n0,0,0\n", 1, 3),
            ("t,elbow\n0,0\n1,1.5\n", 3, 2),
            ("t,elbow\n0,0\n0.1,0.3\n", 3, 2),
        ];
        for (text, line, column) in cases {
            let e = err(text);
            assert_eq!((e.line, e.column), (line, column), "{text:?}: {e}");
        }
        let e = err("t,wrist\n0,0\n0.5,1.5\n");
        assert_eq!(
            e.to_string(),
            "line 3, column 2: position 1.5 rad is outside joint wrist's soft limits [-1, 1] rad"
        );
        assert!(
            err("t,wrist\n0,0\n0.1,0.3\n")
                .to_string()
                .contains("3.000000 rad/s")
        );
    }
}
