//! The command line of `replay`.

use std::path::PathBuf;

use clap::{Parser, Subcommand, ValueEnum};
use replay::stream::DEFAULT_FIRST_LINES;
use twin_cli::RigArgs;

#[derive(Parser)]
#[command(name = "replay", version, about = "Replay captured cart-pole logs against the twin")]
pub struct Cli {
    #[command(subcommand)]
    pub command: Cmd,
}

#[derive(Clone, Copy, ValueEnum, PartialEq, Eq)]
pub enum Format {
    /// By the file name: *.csv → csv, anything else → firmware.
    Auto,
    /// The firmware's telemetry log (docs/serial-log.md).
    Firmware,
    /// A CSV log with --columns (or --mapping).
    Csv,
}

#[derive(Clone, Copy, ValueEnum, PartialEq, Eq)]
pub enum PendulumArg {
    /// Detached when the log has no pendulum angle, else attached.
    Auto,
    Attached,
    Detached,
}

#[derive(Clone, Copy, ValueEnum, PartialEq, Eq)]
pub enum ModeArg {
    Open,
    Closed,
}

#[derive(Subcommand)]
pub enum Cmd {
    /// Replay a log against the twin and the first-order fit.
    Run(RunArgs),
    /// Identify rig parameters from logs: output error through the twin.
    Identify(IdentifyArgs),
    /// Stream a firmware log and report its damage (exit 1 if any).
    Check {
        file: PathBuf,
        /// Line numbers kept per damage kind.
        #[arg(long, default_value_t = DEFAULT_FIRST_LINES)]
        first_lines: usize,
        #[arg(long)]
        json: Option<PathBuf>,
    },
    /// Record a serial port to a file (raw bytes, fsync every second).
    Capture {
        #[arg(long)]
        port: String,
        #[arg(long, default_value_t = 1_000_000)]
        baud: u32,
        #[arg(long)]
        out: PathBuf,
        /// Stop after S seconds (default: until Ctrl-C or the port closes).
        #[arg(long)]
        duration: Option<f64>,
        /// No live statistics.
        #[arg(short, long)]
        quiet: bool,
        /// Add to FILE when it exists (a capture never overwrites one).
        #[arg(long)]
        append: bool,
        /// When the port closes or vanishes, wait for it to come back and
        /// go on into the same file (default: stop).
        #[arg(long)]
        reconnect: bool,
    },
}

#[derive(clap::Args)]
pub struct RunArgs {
    pub file: PathBuf,
    #[arg(long, value_enum, default_value_t = Format::Auto)]
    pub format: Format,
    /// CSV columns in order: index, time_us, time_ms, time_s,
    /// pulley_angle_rad, pulley_angle_deg, cart_counts, x_m, x_mm,
    /// theta_rad, theta_deg, pendulum_counts, duty, duty_fraction, skip.
    #[arg(long)]
    pub columns: Option<String>,
    /// A TOML column mapping (keys in docs/replay.md); flags win over it.
    #[arg(long)]
    pub mapping: Option<PathBuf>,
    /// A constant signed duty (counts of 255; + = the direction that
    /// increases the position column).
    #[arg(long, allow_hyphen_values = true)]
    pub duty: Option<f64>,
    /// Where a constant-duty step begins: first-sample (default), motion
    /// (the last sample before the position first changes) or seconds
    /// after the first sample.
    #[arg(long)]
    pub step_start: Option<String>,
    #[arg(long, allow_hyphen_values = true)]
    pub x_sign: Option<f64>,
    #[arg(long, allow_hyphen_values = true)]
    pub x_offset_m: Option<f64>,
    #[arg(long, allow_hyphen_values = true)]
    pub theta_sign: Option<f64>,
    #[arg(long, allow_hyphen_values = true)]
    pub theta_offset_rad: Option<f64>,
    /// Pulley radius for pulley_angle_*/cart_counts columns (default: the rig's).
    #[arg(long)]
    pub pulley_radius_m: Option<f64>,
    /// CSV delimiter: one character, `tab` or `whitespace`.
    #[arg(long)]
    pub delimiter: Option<String>,
    #[command(flatten)]
    pub rig: RigArgs,
    /// Firmware log segment (0-based, one per header); default the longest.
    #[arg(long)]
    pub segment: Option<usize>,
    /// open or closed; default closed for firmware logs with RUNNING records.
    #[arg(long, value_enum)]
    pub mode: Option<ModeArg>,
    /// Was the pendulum on the cart? (open-loop; closed-loop always attached)
    #[arg(long, value_enum, default_value_t = PendulumArg::Auto)]
    pub pendulum: PendulumArg,
    /// The twin's starting x, m (open-loop); default: the recorded excursion centred on the track.
    #[arg(long, allow_hyphen_values = true)]
    pub x0: Option<f64>,
    /// Latency from the sample to the motor, s (default: the log header's, 0 for CSV).
    #[arg(long)]
    pub latency_s: Option<f64>,
    /// |x error| that counts as divergence, m.
    #[arg(long, default_value_t = 0.01)]
    pub diverge_x: f64,
    /// |θ error| that counts as divergence, rad.
    #[arg(long, default_value_t = 0.05)]
    pub diverge_theta: f64,
    /// |duty error| that counts as divergence (closed-loop), counts.
    #[arg(long, default_value_t = 10.0)]
    pub diverge_duty: f64,
    /// Fail (exit 1) when the twin's position RMSE exceeds M metres.
    #[arg(long)]
    pub max_rmse_x: Option<f64>,
    /// Fail (exit 1) when the twin's angle RMSE exceeds R radians.
    #[arg(long)]
    pub max_rmse_theta: Option<f64>,
    /// Fail (exit 1) when the twin's position RMSE is above the fit's.
    #[arg(long)]
    pub require_beat_fit: bool,
    #[arg(long)]
    pub json: Option<PathBuf>,
    #[arg(long)]
    pub csv: Option<PathBuf>,
    #[arg(long)]
    pub rrd: Option<PathBuf>,
    /// Line numbers kept per damage kind.
    #[arg(long, default_value_t = DEFAULT_FIRST_LINES)]
    pub first_lines: usize,
    /// Short-horizon prediction: windows of H seconds every H seconds, each
    /// from the logged state (closed-loop logs).
    #[arg(long, value_name = "H")]
    pub horizon: Option<f64>,
    /// Predict each segment of an open-loop log from its logged start (a
    /// packet or command change, or a gap, starts one).
    #[arg(long, conflicts_with = "horizon")]
    pub segments: bool,
    /// Only the verdict line.
    #[arg(short, long)]
    pub quiet: bool,
}

#[derive(clap::Args)]
pub struct IdentifyArgs {
    /// CSV logs (each through a mapping: --mapping, or the rig's
    /// logs/STEM.toml).
    #[arg(required = true)]
    pub logs: Vec<PathBuf>,
    #[command(flatten)]
    pub rig: RigArgs,
    /// A mapping per log, in the same order (or one for every log).
    #[arg(long)]
    pub mapping: Vec<PathBuf>,
    /// What to fit: cart, pendulum, all, latency (the logs' command
    /// latency, reported for the mappings), or parameter keys, comma-separated.
    #[arg(long)]
    pub fit: String,
    /// Cut every log into windows of H seconds (closed-loop logs).
    #[arg(long, value_name = "H")]
    pub horizon: Option<f64>,
    /// Write the result into this rig.toml's [measured] table.
    #[arg(long)]
    pub out: Option<PathBuf>,
    #[arg(long)]
    pub json: Option<PathBuf>,
    /// A Rerun recording: every log with the prediction before and after
    /// identification, the builder's model and the errors.
    #[arg(long)]
    pub rrd: Option<PathBuf>,
    /// A static summary, SVG or PNG by the extension: per log, logged and
    /// predicted position and angle and the errors.
    #[arg(long, value_name = "FILE.svg|FILE.png")]
    pub plot: Option<PathBuf>,
    /// Skip the cross-validation fits.
    #[arg(long)]
    pub no_cross_validation: bool,
    /// Residual scale of the position, m.
    #[arg(long, default_value_t = 1e-3)]
    pub sigma_x: f64,
    /// Residual scale of the angle, rad.
    #[arg(long, default_value_t = 1e-2)]
    pub sigma_theta: f64,
    /// How the logs weigh in the fit: equally, or each relative to the
    /// builder's model's error on it (the rig's baseline.toml).
    #[arg(long, value_enum, default_value_t = Weigh::Equal)]
    pub weigh: Weigh,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Weigh {
    Equal,
    RelativeToBuilder,
}
