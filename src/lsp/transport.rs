//! The stdio transport of `islc lsp`: `Content-Length` framing that survives any malformed
//! frame.
//!
//! `lsp_server::Connection::stdio` ends its reader thread at the first bad frame (and allocates
//! whatever `Content-Length` claims), which closes the connection and ends the server. Here a
//! bad frame is answered with a JSON-RPC error and the next frame is read:
//! - no or unparsable `Content-Length`, a header line that is not `Name: value`, a header line or
//!   a claimed length over the limits: `-32700` (parse error, `id: null`), and the reader resyncs
//!   on the next line holding `Content-Length:`;
//! - a body that is not UTF-8 JSON: `-32700`; JSON that is not a request, response or
//!   notification (missing `method`, an `id` of the wrong type, ...): `-32600` (invalid request),
//!   with the message's `id` when it has a usable one.
//!
//! Error replies are written by the reader itself, under the same lock as the server's messages,
//! so frames never interleave.

use lsp_server::{Connection, Message};
use serde_json::{Value, json};
use std::io::{self, BufRead, Read, Write};
use std::sync::{Arc, Mutex};

/// The largest body accepted (the source size limit is 16 MiB; JSON escaping can double it).
pub const MAX_FRAME_BYTES: usize = 64 * 1024 * 1024;
/// The longest header line accepted.
const MAX_HEADER_LINE: u64 = 8 * 1024;

/// JSON-RPC error codes.
pub const PARSE_ERROR: i64 = -32700;
pub const INVALID_REQUEST: i64 = -32600;

/// One frame read from the client.
#[derive(Debug, PartialEq)]
pub enum Frame {
    /// The input ended (between frames or inside one).
    Eof,
    /// A malformed header block, with what was wrong.
    Bad(String),
    /// A body of the announced length.
    Body(Vec<u8>),
}

fn header_start(line: &str) -> Option<usize> {
    line.to_ascii_lowercase().find("content-length:")
}

/// Read one frame. Never allocates more than the limits, whatever the input claims.
pub fn read_frame(inp: &mut impl BufRead) -> io::Result<Frame> {
    read_frame_after_junk(inp).map(|(_, f)| f)
}

/// [`read_frame`], and what was wrong with data skipped before the frame's header: a header
/// that starts in the middle of a line ends what came before it (most often the body of a frame
/// whose header was bad, so that its length was unknown), and starts a frame of its own.
fn read_frame_after_junk(inp: &mut impl BufRead) -> io::Result<(Option<String>, Frame)> {
    let mut length: Option<usize> = None;
    let mut problem: Option<String> = None;
    let mut skipped: Option<String> = None;
    let mut any = false;
    loop {
        let mut raw = Vec::new();
        let n = inp.by_ref().take(MAX_HEADER_LINE).read_until(b'\n', &mut raw)?;
        if n == 0 {
            return Ok((skipped, Frame::Eof));
        }
        if !raw.ends_with(b"\n") && n as u64 == MAX_HEADER_LINE {
            // Discard the rest of the overlong line, in bounded pieces.
            loop {
                let mut rest = Vec::new();
                let m = inp.by_ref().take(MAX_HEADER_LINE).read_until(b'\n', &mut rest)?;
                if m == 0 || rest.ends_with(b"\n") {
                    break;
                }
            }
            problem.get_or_insert_with(|| format!("header line longer than {MAX_HEADER_LINE} bytes"));
            any = true;
            continue;
        }
        let line = String::from_utf8_lossy(&raw);
        let line = line.trim_end_matches(['\r', '\n']);
        if line.is_empty() {
            if any {
                break;
            }
            continue; // blank lines between frames
        }
        any = true;
        // After a garbage body the next frame's header may follow on the same line: what came
        // before it is skipped (reported by the caller), and the header starts a new frame.
        let line = match header_start(line) {
            Some(i) if i > 0 => {
                skipped =
                    Some(problem.take().unwrap_or_else(|| "unexpected data before a header".to_string()));
                length = None;
                &line[i..]
            }
            _ => line,
        };
        match line.split_once(':') {
            Some((name, value)) if name.trim().eq_ignore_ascii_case("content-length") => {
                match value.trim().parse::<usize>() {
                    Ok(n) if n <= MAX_FRAME_BYTES => length = Some(n),
                    Ok(n) => {
                        problem.get_or_insert_with(|| {
                            format!("Content-Length {n} exceeds the limit of {MAX_FRAME_BYTES} bytes")
                        });
                    }
                    Err(_) => {
                        problem.get_or_insert_with(|| format!("bad Content-Length `{}`", value.trim()));
                    }
                }
            }
            Some((name, _))
                if !name.is_empty() && name.bytes().all(|b| b.is_ascii_alphanumeric() || b == b'-') => {}
            _ => {
                let shown: String = line.chars().take(80).collect();
                problem.get_or_insert_with(|| format!("malformed header line `{shown}`"));
            }
        }
    }
    let frame = match (problem, length) {
        // A frame with a valid length is consumed even if another header was bad: the stream
        // stays in sync.
        (Some(p), Some(n)) => {
            io::copy(&mut inp.by_ref().take(n as u64), &mut io::sink())?;
            Frame::Bad(p)
        }
        (Some(p), None) => Frame::Bad(p),
        (None, None) => Frame::Bad("no Content-Length header".to_string()),
        (None, Some(n)) => {
            let mut body = Vec::with_capacity(n);
            inp.by_ref().take(n as u64).read_to_end(&mut body)?;
            if body.len() < n {
                return Ok((skipped, Frame::Eof));
            }
            Frame::Body(body)
        }
    };
    Ok((skipped, frame))
}

/// A JSON-RPC error response.
pub fn error_response(id: Value, code: i64, message: &str) -> Value {
    json!({"jsonrpc": "2.0", "id": id, "error": {"code": code, "message": message}})
}

/// Turn a body into a message, or into the error response it deserves.
pub fn decode(body: &[u8]) -> Result<Message, Value> {
    let v: Value = serde_json::from_slice(body).map_err(|e| {
        error_response(Value::Null, PARSE_ERROR, &format!("parse error: the body is not JSON ({e})"))
    })?;
    if !v.is_object() {
        // Serde would read some arrays as a message (its sequence form of a struct).
        return Err(error_response(
            Value::Null,
            INVALID_REQUEST,
            "invalid request: a message must be a JSON object",
        ));
    }
    let id = match v.get("id") {
        Some(id @ (Value::Number(_) | Value::String(_))) => id.clone(),
        _ => Value::Null,
    };
    let invalid = |e: &dyn std::fmt::Display| {
        error_response(id.clone(), INVALID_REQUEST, &format!("invalid request: {e}"))
    };
    // Decided by the fields present, not by trying each variant: serde's untagged enum would
    // read a request with an unusable `id` (an object, 2^40, 4.5) as a notification, and its
    // answer would never come.
    let has_id = v.get("id").is_some_and(|i| !i.is_null());
    let has_method = v.get("method").is_some();
    match (has_id, has_method) {
        (true, true) => serde_json::from_value::<lsp_server::Request>(v).map(Message::Request).map_err(|e| {
            invalid(&format!("not a valid request ({e}); an id is a 32-bit integer or a string"))
        }),
        (false, true) => serde_json::from_value::<lsp_server::Notification>(v)
            .map(Message::Notification)
            .map_err(|e| invalid(&format!("not a valid notification ({e})"))),
        (true, false) => serde_json::from_value::<lsp_server::Response>(v)
            .map(Message::Response)
            .map_err(|e| invalid(&format!("not a valid response ({e})"))),
        (false, false) => {
            Err(invalid(&"a message needs a `method` (request, notification) or an `id` (response)"))
        }
    }
}

/// Read frames until the input ends or an `exit` notification has been passed on. Each good
/// message goes to `send` (which returns false once the server is gone); each bad frame's
/// error response to `reply`.
pub fn read_loop(
    inp: &mut impl BufRead,
    send: &mut dyn FnMut(Message) -> bool,
    reply: &mut dyn FnMut(&Value) -> io::Result<()>,
) -> io::Result<()> {
    // Whether the last frame's header was bad: data up to the next header is then its body
    // (already answered), not a mistake of its own.
    let mut after_bad_header = false;
    loop {
        let (skipped, frame) = read_frame_after_junk(inp)?;
        if let Some(why) = skipped
            && !after_bad_header
        {
            reply(&error_response(Value::Null, PARSE_ERROR, &format!("parse error: {why}")))?;
        }
        after_bad_header = matches!(frame, Frame::Bad(_));
        let msg = match frame {
            Frame::Eof => return Ok(()),
            Frame::Bad(why) => {
                reply(&error_response(Value::Null, PARSE_ERROR, &format!("parse error: {why}")))?;
                continue;
            }
            Frame::Body(body) => match decode(&body) {
                Ok(m) => m,
                Err(resp) => {
                    reply(&resp)?;
                    continue;
                }
            },
        };
        let exit = matches!(&msg, Message::Notification(n) if n.method == "exit");
        if !send(msg) || exit {
            return Ok(());
        }
    }
}

fn write_frame(out: &mut impl Write, body: &str) -> io::Result<()> {
    write!(out, "Content-Length: {}\r\n\r\n{body}", body.len())?;
    out.flush()
}

/// The writer thread, to be joined after the server's connection is dropped.
pub struct Transport {
    writer: std::thread::JoinHandle<()>,
}

impl Transport {
    pub fn join(self) -> Result<(), String> {
        self.writer.join().map_err(|_| "the LSP writer thread panicked".to_string())
    }
}

/// A connection on stdin/stdout with a robust reader (see the module documentation).
pub fn stdio() -> (Connection, Transport) {
    let (server, client) = Connection::memory();
    let out = Arc::new(Mutex::new(io::stdout()));
    let w_out = Arc::clone(&out);
    let from_server = client.receiver;
    let writer = std::thread::spawn(move || {
        for msg in from_server {
            let Ok(mut o) = w_out.lock() else { return };
            if msg.write(&mut *o).is_err() {
                return;
            }
        }
    });
    let to_server = client.sender;
    // The reader is detached: it may be blocked on stdin when the server exits.
    std::thread::spawn(move || {
        let stdin = io::stdin();
        let mut send = |m: Message| to_server.send(m).is_ok();
        let mut reply = |v: &Value| -> io::Result<()> {
            let mut o = out.lock().map_err(|_| io::Error::other("stdout lock poisoned"))?;
            write_frame(&mut *o, &v.to_string())
        };
        let _ = read_loop(&mut stdin.lock(), &mut send, &mut reply);
    });
    (server, Transport { writer })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn frame(body: &str) -> String {
        format!("Content-Length: {}\r\n\r\n{body}", body.len())
    }

    /// Every kind of malformed frame is answered and the good frame after it still arrives.
    #[test]
    fn malformed_frames_are_answered_and_the_stream_resyncs() {
        let good = r#"{"jsonrpc":"2.0","id":7,"method":"textDocument/hover","params":{}}"#;
        let bad: Vec<(String, i64)> = vec![
            ("Content-Length: abc\r\n\r\n".into(), PARSE_ERROR),
            ("Content-Length: -5\r\n\r\n".into(), PARSE_ERROR),
            ("Content-Type: x\r\n\r\n".into(), PARSE_ERROR),
            ("garbage without colon\r\n\r\n".into(), PARSE_ERROR),
            ("Content-Length: 99999999999999\r\n\r\n".into(), PARSE_ERROR),
            (format!("X: {}\r\n\r\n", "y".repeat(20_000)), PARSE_ERROR),
            (frame("{not json"), PARSE_ERROR),
            (frame("\u{0}\u{1}"), PARSE_ERROR),
            (frame(r#"{"jsonrpc":"2.0","id":3}"#), INVALID_REQUEST),
            (frame(r#"{"jsonrpc":"2.0","id":4.5,"method":1}"#), INVALID_REQUEST),
            (frame(r#"{"jsonrpc":"2.0","id":{"x":1},"method":"m"}"#), INVALID_REQUEST),
            (frame(r#"{"jsonrpc":"2.0","id":1099511627776,"method":"m"}"#), INVALID_REQUEST),
            (frame(r#"{"jsonrpc":"2.0","method":5}"#), INVALID_REQUEST),
            (frame("[1,2,3]"), INVALID_REQUEST),
            (frame("[]"), INVALID_REQUEST),
            (frame(r#"["2.0", 1, "m"]"#), INVALID_REQUEST),
            (frame("null"), INVALID_REQUEST),
        ];
        for (b, code) in bad {
            let input = format!("{b}{}", frame(good));
            let mut got = Vec::new();
            let mut errors = Vec::new();
            read_loop(
                &mut io::Cursor::new(input.into_bytes()),
                &mut |m| {
                    got.push(m);
                    true
                },
                &mut |v| {
                    errors.push(v.clone());
                    Ok(())
                },
            )
            .unwrap();
            assert_eq!(errors.len(), 1, "{b:?}: {errors:?}");
            assert_eq!(errors[0]["error"]["code"], code, "{b:?}: {errors:?}");
            assert_eq!(got.len(), 1, "{b:?}: the good frame after the bad one must arrive");
            assert!(matches!(&got[0], Message::Request(r) if r.method == "textDocument/hover"));
        }
    }

    /// A bad header followed by a body (its length unknown, so the body runs into the next
    /// header, on the same line): one error, and the next valid request is read (it was lost,
    /// with the one after it when the body spanned lines). Junk before a header with no bad
    /// frame before it is answered on its own, and the frame after it read too.
    #[test]
    fn the_body_of_a_frame_with_a_bad_header_does_not_swallow_the_next_frame() {
        let good = r#"{"jsonrpc":"2.0","id":7,"method":"textDocument/hover","params":{}}"#;
        let next = r#"{"jsonrpc":"2.0","id":8,"method":"textDocument/hover","params":{}}"#;
        for b in [
            "Content-Length: abc\r\n\r\n{\"jsonrpc\":\"2.0\",\"id\":2,\"method\":\"m\"}".to_string(),
            "Content-Length: 99999999999999\r\n\r\n{\"id\":2}".to_string(),
            "Content-Type: x\r\n\r\n{\n  \"jsonrpc\": \"2.0\",\n  \"id\": 2\n}".to_string(),
            "junk without a header".to_string(),
        ] {
            let input = format!("{b}{}{}", frame(good), frame(next));
            let (mut got, mut errors) = (Vec::new(), Vec::new());
            read_loop(
                &mut io::Cursor::new(input.into_bytes()),
                &mut |m| {
                    got.push(m);
                    true
                },
                &mut |v| {
                    errors.push(v.clone());
                    Ok(())
                },
            )
            .unwrap();
            assert_eq!(errors.len(), 1, "{b:?}: {errors:?}");
            assert_eq!(errors[0]["error"]["code"], PARSE_ERROR, "{b:?}");
            let ids: Vec<String> = got
                .iter()
                .map(|m| match m {
                    Message::Request(r) => r.id.to_string(),
                    other => format!("{other:?}"),
                })
                .collect();
            assert_eq!(ids, ["7", "8"], "{b:?}");
        }
    }

    #[test]
    fn invalid_request_keeps_its_id_and_truncated_input_is_eof() {
        let Err(v) = decode(br#"{"jsonrpc":"2.0","id":"a","params":1}"#) else { panic!("invalid") };
        assert_eq!(v["id"], "a");
        let mut c = io::Cursor::new(b"Content-Length: 100\r\n\r\n{}".to_vec());
        assert_eq!(read_frame(&mut c).unwrap(), Frame::Eof);
    }
}
