//! `replay identify --plot`'s picture: one row per log, or a clear refusal.

use model::Rig;
use replay::identify::{IdentifyOptions, identify};

#[path = "../../replay/tests/synthetic/mod.rs"]
mod synthetic;
use synthetic::synthetic;

#[test]
fn the_plot_is_a_png_of_one_row_per_log_or_a_clear_refusal() {
    let seed = Rig::seed().as_measured().unwrap();
    let cases = vec![synthetic(&seed, 40, "d40"), synthetic(&seed, -60, "d-60")];
    let mut opts = IdentifyOptions::new(vec!["motor.torque_constant_n_m_a"]);
    opts.cross_validate = false;
    let r = identify(&cases, &Rig::seed(), &opts).unwrap();
    let dir = test_support::scratch("identify_plot");
    let png_path = dir.join("id.png");
    match replay_cli::plot::write_identify_plot(&png_path, &cases, &r) {
        Ok(()) => {
            let decoder = png::Decoder::new(std::io::BufReader::new(std::fs::File::open(&png_path).unwrap()));
            let reader = decoder.read_info().unwrap();
            let info = reader.info();
            // Cart-only logs: two panels (x, its error) per row, a row per log.
            assert_eq!((info.width, info.height), (2 * 520, 2 * 260));
        }
        Err(e) => {
            let e = e.to_string();
            assert!(e.contains("TrueType font") && e.contains("CARTPOLE_FONT"), "{e}");
            test_support::required("the_plot_is_a_png...", std::path::PathBuf::from(replay_cli::plot::FONT_CANDIDATES[0]), "a TrueType font for --plot (fonts-dejavu-core)");
        }
    }
    let e = replay_cli::plot::write_identify_plot(&dir.join("id.pdf"), &cases, &r).unwrap_err().to_string();
    assert!(e.contains("expected a file name ending in .svg or .png"), "{e}");
}
