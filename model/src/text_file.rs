//! Reading the text files people write (URDF, rig.toml, scenarios, gains)
//! with a bound: a path to a device or a runaway file must give an error,
//! not an out-of-memory kill or a read that never ends.

use std::io::Read;
use std::path::Path;

/// The largest description file read, bytes: the seed's URDF is 6 kB and
/// its rig.toml 12 kB; 16 MiB leaves three orders of magnitude.
pub const MAX_TEXT_FILE_BYTES: u64 = 16 * 1024 * 1024;

/// The file's text, refused (with the reason) when it is not UTF-8 or longer
/// than `max_bytes`; reads at most `max_bytes + 1` bytes whatever the file.
pub fn read_bounded(path: &Path, max_bytes: u64) -> Result<String, String> {
    let file = std::fs::File::open(path).map_err(|e| e.to_string())?;
    let mut bytes = Vec::new();
    file.take(max_bytes + 1).read_to_end(&mut bytes).map_err(|e| e.to_string())?;
    if bytes.len() as u64 > max_bytes {
        return Err(format!("longer than {max_bytes} bytes: not a description file (is it the right path?)"));
    }
    String::from_utf8(bytes).map_err(|e| format!("not UTF-8 text (byte {} is invalid)", e.utf8_error().valid_up_to()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_device_that_never_ends_is_refused_after_the_bound() {
        let e = read_bounded(Path::new("/dev/zero"), 1024).unwrap_err();
        assert!(e.contains("longer than 1024 bytes"), "{e}");
    }

    #[test]
    fn a_short_file_is_read_and_bad_utf8_is_placed() {
        let dir = std::env::temp_dir().join(format!("text_file_{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let ok = dir.join("ok.txt");
        std::fs::write(&ok, "hello").unwrap();
        assert_eq!(read_bounded(&ok, 5).unwrap(), "hello");
        assert!(read_bounded(&ok, 4).is_err());
        let bad = dir.join("bad.txt");
        std::fs::write(&bad, b"ab\xffcd").unwrap();
        assert!(read_bounded(&bad, 100).unwrap_err().contains("byte 2"));
    }
}
