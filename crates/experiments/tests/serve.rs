//! `experiments serve` as a process: it prints the address it listens on, serves the page and
//! the API over HTTP (a query equal to `query --json`, a bad spec a 400 with the caret, and it
//! goes on serving), a second server on its port exits 2 naming the port, Ctrl-C stops it
//! cleanly, and a successor-feature agent is served beside a logic one.

mod common;

use std::io::{BufRead, BufReader, Read, Write};
use std::net::TcpStream;
use std::process::{Child, Command, Stdio};

use serde_json::{Value, json};

const AGENT: &str = "5x5-o2";

/// A running server, killed when dropped (a failed test leaves no process behind).
struct Server {
    child: Child,
    /// `127.0.0.1:PORT`.
    addr: String,
}

impl Drop for Server {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// Starts `serve --port 0 --agent AGENT` and reads the address from its first line.
fn start() -> Server {
    start_with(&[AGENT])
}

/// Starts `serve --port 0` with an `--agent` of each of `agents`.
fn start_with(agents: &[&str]) -> Server {
    let mut child = common::bin()
        .args(["serve", "--port", "0"])
        .args(agents.iter().flat_map(|a| ["--agent", a]))
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("the experiments binary starts");
    let mut line = String::new();
    let stdout = child.stdout.take().expect("its stdout");
    BufReader::new(stdout)
        .read_line(&mut line)
        .expect("a line on stdout");
    let addr = line
        .trim()
        .strip_prefix("listening on http://")
        .unwrap_or_else(|| panic!("not the address: {line:?}"))
        .to_string();
    Server { child, addr }
}

/// One HTTP/1.1 request (`body`: a JSON POST); the status and the response's body.
fn http(addr: &str, path: &str, body: Option<&Value>) -> (u16, String) {
    let mut s = TcpStream::connect(addr).expect("the server accepts");
    let req = match body {
        None => format!("GET {path} HTTP/1.1\r\nHost: {addr}\r\nConnection: close\r\n\r\n"),
        Some(b) => {
            let b = b.to_string();
            format!(
                "POST {path} HTTP/1.1\r\nHost: {addr}\r\nConnection: close\r\n\
                 Content-Type: application/json\r\nContent-Length: {}\r\n\r\n{b}",
                b.len()
            )
        }
    };
    s.write_all(req.as_bytes()).unwrap();
    let mut out = String::new();
    s.read_to_string(&mut out).unwrap();
    let (head, body) = out.split_once("\r\n\r\n").expect("a head and a body");
    assert!(!head.to_ascii_lowercase().contains("chunked"), "{head}");
    let status = head
        .split_whitespace()
        .nth(1)
        .and_then(|c| c.parse().ok())
        .unwrap_or_else(|| panic!("no status in {head}"));
    (status, body.to_string())
}

fn json_of(text: &str) -> Value {
    serde_json::from_str(text).unwrap_or_else(|e| panic!("{e}: {text}"))
}

#[test]
fn serves_the_page_and_query_json_and_refuses_a_taken_port() {
    let server = start();
    let addr = &server.addr;
    let (status, health) = http(addr, "/api/health", None);
    assert_eq!(status, 200, "{health}");
    assert_eq!(json_of(&health), json!({"status": "ok", "agents": 1}));
    let (status, page) = http(addr, "/", None);
    assert_eq!(status, 200);
    assert!(
        page.contains(r#"<script type="module" src="/app.js">"#),
        "{page}"
    );

    let spec = "o2 >= .5 & !o1";
    let (status, answer) = http(
        addr,
        "/api/query",
        Some(&json!({"agent": AGENT, "spec": spec})),
    );
    assert_eq!(status, 200, "{answer}");
    let cli = common::ok(&["query", "--agent", AGENT, spec, "--json"]);
    assert_eq!(answer, cli.trim_end(), "the very text query --json prints");
    assert_eq!(json_of(&answer), json_of(&cli));

    // A bad spec is a 400 with the caret, and the server goes on serving.
    let bad = json!({"agent": AGENT, "spec": "o1 & & o2"});
    let (status, err) = http(addr, "/api/query", Some(&bad));
    assert_eq!(status, 400);
    let err = json_of(&err)["error"].as_str().unwrap().to_string();
    assert!(err.contains('^') && err.contains("o1 & & o2"), "{err}");
    assert_eq!(http(addr, "/api/health", None).0, 200);

    // A second server on the same port: exit 2 naming the port.
    let port = addr.rsplit(':').next().unwrap();
    let out = common::run(&["serve", "--port", port, "--agent", AGENT]);
    let err = common::refused(out, "a second server on a taken port");
    assert!(err.contains(port) && !err.contains("panicked"), "{err}");
}

#[test]
fn ctrl_c_stops_it_cleanly() {
    let mut server = start();
    assert_eq!(http(&server.addr, "/api/health", None).0, 200);
    let pid = server.child.id().to_string();
    let sent = Command::new("kill").args(["-INT", &pid]).status().unwrap();
    assert!(sent.success());
    let status = server.child.wait().unwrap();
    let mut err = String::new();
    server
        .child
        .stderr
        .take()
        .unwrap()
        .read_to_string(&mut err)
        .unwrap();
    assert!(status.success(), "{status}: {err}");
    assert!(err.contains("stopped"), "{err}");
}

#[test]
fn serves_a_successor_feature_agent_with_its_kind() {
    let root = tempfile::tempdir().unwrap();
    let out = root.path().join("zs");
    common::ok(&["zero-shot", "--quick", "--out", out.to_str().unwrap()]);
    let sf = out.join("checkpoints/sf-gpi.ckpt");
    let sf = sf.to_str().unwrap();
    let server = start_with(&[AGENT, sf]);
    let (status, listing) = http(&server.addr, "/api/agents", None);
    assert_eq!(status, 200, "{listing}");
    let listing = json_of(&listing);
    let served: Vec<(Value, Value)> = listing["worlds"]
        .as_array()
        .unwrap()
        .iter()
        .flat_map(|w| w["agents"].as_array().unwrap().clone())
        .map(|a| (a["name"].clone(), a["kind"].clone()))
        .collect();
    assert_eq!(
        served,
        [
            (json!(AGENT), json!("logic")),
            (json!("sf-gpi"), json!("sf-gpi"))
        ]
    );
    let spec = "o1 >= .8 & o3 <= .6";
    let ask = json!({"agent": "sf-gpi", "spec": spec});
    let (status, answer) = http(&server.addr, "/api/query", Some(&ask));
    assert_eq!(status, 200, "{answer}");
    let cli = common::ok(&["query", "--agent", sf, spec, "--json"]);
    assert_eq!(answer, cli.trim_end(), "the very text query --json prints");
    let (status, view) = http(&server.addr, "/api/view", Some(&ask));
    assert_eq!(status, 200, "{view}");
    assert_eq!(json_of(&view)["map"]["kind"], "grid");
}
