//! The compared traces of a replay, one row per recorded sample, handed to
//! sinks as the twin produces them: the CSV and the Rerun recording are
//! written while the replay runs (a 10-hour log is never held), and a
//! whole-trace replay collects the same rows into vectors.

use std::io::Write;
use std::path::{Path, PathBuf};


use crate::error::ReplayError;

/// One recorded sample and what the twin and the fit made of it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Row {
    /// From the first compared sample, s.
    pub t_s: f64,
    pub x_recorded: f64,
    pub x_twin: f64,
    pub x_fit: f64,
    /// (recorded, twin) when the log has the angle.
    pub theta: Option<(f64, f64)>,
    pub duty_recorded: i16,
    pub duty_twin: i16,
}

/// Where rows go.
pub trait RowSink {
    fn row(&mut self, row: &Row) -> Result<(), ReplayError>;
    /// After the last row, with the replay's notes.
    fn finish(&mut self, _notes: &[String]) -> Result<(), ReplayError> {
        Ok(())
    }
}

/// Several sinks as one.
pub struct Tee<'a>(pub Vec<&'a mut dyn RowSink>);

impl RowSink for Tee<'_> {
    fn row(&mut self, row: &Row) -> Result<(), ReplayError> {
        self.0.iter_mut().try_for_each(|s| s.row(row))
    }

    fn finish(&mut self, notes: &[String]) -> Result<(), ReplayError> {
        self.0.iter_mut().try_for_each(|s| s.finish(notes))
    }
}

/// The rows as columns (a whole-trace replay).
#[derive(Debug, Clone, Default)]
pub struct Columns {
    pub t_s: Vec<f64>,
    pub x_recorded: Vec<f64>,
    pub x_twin: Vec<f64>,
    pub x_fit: Vec<f64>,
    pub theta_recorded: Option<Vec<f64>>,
    pub theta_twin: Option<Vec<f64>>,
    pub duty_recorded: Vec<i16>,
    pub duty_twin: Vec<i16>,
}

impl Columns {
    pub fn len(&self) -> usize {
        self.t_s.len()
    }

    pub fn is_empty(&self) -> bool {
        self.t_s.is_empty()
    }

    pub fn row_at(&self, i: usize) -> Row {
        Row {
            t_s: self.t_s[i],
            x_recorded: self.x_recorded[i],
            x_twin: self.x_twin[i],
            x_fit: self.x_fit[i],
            theta: self.theta_recorded.as_ref().zip(self.theta_twin.as_ref()).map(|(a, b)| (a[i], b[i])),
            duty_recorded: self.duty_recorded[i],
            duty_twin: self.duty_twin[i],
        }
    }

    /// Every row into `sink`, then its finish.
    pub fn feed(&self, sink: &mut dyn RowSink, notes: &[String]) -> Result<(), ReplayError> {
        (0..self.len()).try_for_each(|i| sink.row(&self.row_at(i)))?;
        sink.finish(notes)
    }
}

impl RowSink for Columns {
    fn row(&mut self, r: &Row) -> Result<(), ReplayError> {
        self.t_s.push(r.t_s);
        self.x_recorded.push(r.x_recorded);
        self.x_twin.push(r.x_twin);
        self.x_fit.push(r.x_fit);
        if let Some((a, b)) = r.theta {
            self.theta_recorded.get_or_insert_with(Vec::new).push(a);
            self.theta_twin.get_or_insert_with(Vec::new).push(b);
        }
        self.duty_recorded.push(r.duty_recorded);
        self.duty_twin.push(r.duty_twin);
        Ok(())
    }
}

/// `t,x_recorded,x_twin,x_fit[,theta_recorded,theta_twin],duty_recorded,duty_twin`,
/// a line per row, buffered.
pub struct CsvRows {
    path: PathBuf,
    out: std::io::BufWriter<std::fs::File>,
    with_theta: bool,
}

impl CsvRows {
    /// Creates `path` (the header names θ's columns when `with_theta`).
    pub fn create(path: &Path, with_theta: bool) -> Result<CsvRows, ReplayError> {
        let f = std::fs::File::create(path).map_err(|e| ReplayError::io(path, e))?;
        let mut rows = CsvRows { path: path.to_path_buf(), out: std::io::BufWriter::new(f), with_theta };
        let theta = if with_theta { ",theta_recorded,theta_twin" } else { "" };
        writeln!(rows.out, "t,x_recorded,x_twin,x_fit{theta},duty_recorded,duty_twin").map_err(|e| ReplayError::io(&rows.path, e))?;
        Ok(rows)
    }
}

impl RowSink for CsvRows {
    fn row(&mut self, r: &Row) -> Result<(), ReplayError> {
        let w = &mut self.out;
        let mut line = || -> std::io::Result<()> {
            write!(w, "{},{},{},{}", r.t_s, r.x_recorded, r.x_twin, r.x_fit)?;
            if let (true, Some((a, b))) = (self.with_theta, r.theta) {
                write!(w, ",{a},{b}")?;
            }
            writeln!(w, ",{},{}", r.duty_recorded, r.duty_twin)
        };
        line().map_err(|e| ReplayError::io(&self.path, e))
    }

    fn finish(&mut self, _: &[String]) -> Result<(), ReplayError> {
        self.out.flush().map_err(|e| ReplayError::io(&self.path, e))
    }
}
