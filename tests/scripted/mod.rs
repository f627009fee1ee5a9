//! A scripted OpenAI-compatible chat-completions server on 127.0.0.1 for the tests:
//! a handler decides each answer from the request (its model, seed, messages) and how
//! many requests came before it.
#![allow(dead_code)]

use std::io::{BufRead, BufReader, Read, Write};
use std::net::{TcpListener, TcpStream};
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};
use std::time::Duration;

/// One answer: a reply's content after a delay, an HTTP status (with headers), a raw
/// 200 body, or a connection that is accepted and never answered.
pub enum Answer {
    Reply { content: String, delay: Duration },
    Status(u16, String),
    StatusWith(u16, String, Vec<(&'static str, &'static str)>),
    Raw(String),
    Hang,
}

impl Answer {
    pub fn now(content: impl Into<String>) -> Answer {
        Answer::Reply {
            content: content.into(),
            delay: Duration::ZERO,
        }
    }
}

pub struct Server {
    pub url: String,
    /// Every request body, in arrival order.
    pub requests: Arc<Mutex<Vec<serde_json::Value>>>,
}

fn read_request(stream: &mut TcpStream) -> Option<serde_json::Value> {
    let mut reader = BufReader::new(stream.try_clone().ok()?);
    let mut len = 0usize;
    loop {
        let mut line = String::new();
        if reader.read_line(&mut line).ok()? == 0 {
            return None;
        }
        let l = line.trim_end();
        if l.is_empty() {
            break;
        }
        if let Some(v) = l.to_ascii_lowercase().strip_prefix("content-length:") {
            len = v.trim().parse().ok()?;
        }
    }
    let mut body = vec![0u8; len];
    reader.read_exact(&mut body).ok()?;
    serde_json::from_slice(&body).ok()
}

/// Serves at most `max` requests (then the thread ends), answering each with
/// `handler(request, index)`. Usage is reported as 100 prompt and 50 completion tokens.
pub fn serve(
    max: usize,
    handler: impl Fn(&serde_json::Value, usize) -> Answer + Send + 'static,
) -> Server {
    let listener = TcpListener::bind("127.0.0.1:0").unwrap();
    let url = format!("http://{}/v1", listener.local_addr().unwrap());
    let requests = Arc::new(Mutex::new(Vec::new()));
    let seen = requests.clone();
    std::thread::spawn(move || {
        for i in 0..max {
            let Ok((mut stream, _)) = listener.accept() else {
                return;
            };
            let body = read_request(&mut stream).unwrap_or(serde_json::Value::Null);
            seen.lock().unwrap().push(body.clone());
            let model = body["model"].as_str().unwrap_or("test-model").to_owned();
            let (status, headers, text) = match handler(&body, i) {
                Answer::Reply { content, delay } => {
                    std::thread::sleep(delay);
                    (200, vec![], reply_json(&model, &content, "stop"))
                }
                Answer::Status(s, b) => (s, vec![], b),
                Answer::StatusWith(s, b, h) => (s, h, b),
                Answer::Raw(b) => (200, vec![], b),
                Answer::Hang => {
                    // Hold the connection open past any client timeout, then let go.
                    std::thread::spawn(move || {
                        std::thread::sleep(Duration::from_secs(20));
                        drop(stream);
                    });
                    continue;
                }
            };
            let mut head = format!("HTTP/1.1 {status} X\r\nContent-Type: application/json\r\nContent-Length: {}\r\nConnection: close\r\n", text.len());
            for (k, v) in headers {
                head.push_str(&format!("{k}: {v}\r\n"));
            }
            head.push_str("\r\n");
            let _ = stream.write_all(head.as_bytes());
            let _ = stream.write_all(text.as_bytes());
        }
    });
    Server { url, requests }
}

/// A chat-completions body with this content and finish reason.
pub fn reply_json(model: &str, content: &str, finish: &str) -> String {
    serde_json::json!({
        "id": "x", "object": "chat.completion", "model": model,
        "choices": [{"index": 0, "message": {"role": "assistant", "content": content}, "finish_reason": finish}],
        "usage": {"prompt_tokens": 100, "completion_tokens": 50, "total_tokens": 150}
    })
    .to_string()
}

/// Serves these answers in order, one per request, then stops.
pub fn serve_script(script: Vec<Answer>) -> Server {
    let n = script.len();
    let queue = Mutex::new(script.into_iter().map(Some).collect::<Vec<_>>());
    serve(n, move |_, i| {
        queue.lock().unwrap()[i]
            .take()
            .expect("one scripted answer per request")
    })
}

/// A good reply for the `crate` scenario of [`crate_scenario`].
pub const GOOD: &str = "import math\n\ndef is_in_constraints_crate(x, y, z):\n    return abs(x - 1.0) <= 0.5 and abs(y) <= 0.5 and 0.0 <= z <= 0.5\n\ndef get_bounding_box_crate():\n    return (0.5, 1.5, -0.5, 0.5, 0.0, 0.5)\n";

/// A one-room scenario in `dir` with one constraint, object `crate` (x 0.5..1.5,
/// y -0.5..0.5, z 0..0.5) between the start and the goal.
pub fn crate_scenario(dir: &Path) -> PathBuf {
    std::fs::write(
        dir.join("w.sdf"),
        "<sdf version='1.7'><world name='room'></world></sdf>",
    )
    .unwrap();
    let s = dir.join("s.toml");
    std::fs::write(
        &s,
        r#"
name = "crate test"
world = "w.sdf"
role = "You are a robot in a room."
start = [0, 0, 0.1]
goal = [3, 0, 0.1]
robot_radius = 0.2
planning_height = 0.1
resolution = 0.1
expected = "solvable"
[[rooms]]
name = "room"
bounds = [-2.0, 5.0, -3.0, 3.0]
[[objects]]
name = "crate"
position = [1.0, 0.0, 0.0]
size = [1.0, 1.0, 0.5]
[[constraints]]
object = "crate"
instruction = "Do not touch the crate."
"#,
    )
    .unwrap();
    s
}
