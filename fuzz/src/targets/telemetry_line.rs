//! One telemetry line, any bytes: `parse_line` refuses or gives a typed line;
//! a record or event it accepts re-encodes (with the firmware's encoder) to
//! a line that parses back to the same value.

use crate::exercise_message;
use controllers::telemetry::{encode_event, encode_record};
use serial_log::{Line, parse_line};

/// The target's property on one input.
pub fn telemetry_line(data: &[u8]) {
    match parse_line(data) {
        Err(e) => exercise_message(&e),
        Ok(Line::Record(r)) => {
            let mut buf = [0u8; 128];
            let n = encode_record(&r, &mut buf).expect("a parsed record fits the longest record");
            assert_eq!(parse_line(&buf[..n]), Ok(Line::Record(r)));
        }
        Ok(Line::Event(e)) => {
            let mut buf = [0u8; 128];
            let n = encode_event(&e, &mut buf).expect("a parsed event fits the longest event");
            assert_eq!(parse_line(&buf[..n]), Ok(Line::Event(e)));
        }
        Ok(Line::Header(h)) => {
            assert_eq!(h.protocol, controllers::telemetry::PROTOCOL_VERSION);
        }
    }
}
