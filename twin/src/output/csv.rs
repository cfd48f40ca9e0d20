//! The CSV trace of a run: one row per physics step (or per period).

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

use super::mode_name;
use crate::error::TwinError;
use crate::sample::{Observer, Sample};

/// Writes `t,x,xdot,theta,thetadot,force,pwm,mode`, one row per physics step
/// or per `period_s`.
pub struct CsvWriter {
    out: BufWriter<File>,
    path: PathBuf,
    period_s: Option<f64>,
    next_t_s: f64,
    error: Option<String>,
}

impl CsvWriter {
    pub fn create(path: &Path, period_s: Option<f64>) -> Result<CsvWriter, TwinError> {
        let file = File::create(path).map_err(|e| TwinError::io(path, format!("cannot create: {e}")))?;
        let mut out = BufWriter::new(file);
        writeln!(out, "t,x,xdot,theta,thetadot,force,pwm,mode").map_err(|e| TwinError::io(path, e))?;
        Ok(CsvWriter { out, path: path.to_path_buf(), period_s, next_t_s: 0.0, error: None })
    }

    /// Flush; reports the first write error, if any happened.
    pub fn finish(mut self) -> Result<(), TwinError> {
        if let Some(e) = self.error.take() {
            return Err(TwinError::io(&self.path, e));
        }
        self.out.flush().map_err(|e| TwinError::io(&self.path, e))
    }
}

impl Observer for CsvWriter {
    fn sample(&mut self, s: &Sample) {
        if self.error.is_some() {
            return;
        }
        if let Some(p) = self.period_s {
            // Half a step of slack so rows land on the intended grid.
            if s.t_s + 1e-9 < self.next_t_s {
                return;
            }
            self.next_t_s += p;
        }
        let st = &s.state;
        if let Err(e) = writeln!(
            self.out,
            "{:.6},{},{},{},{},{},{},{}",
            s.t_s, st.x_m, st.x_dot_m_s, st.theta_rad, st.theta_dot_rad_s, s.force_n, s.duty, mode_name(s)
        ) {
            self.error = Some(e.to_string());
        }
    }
}

