//! `manus serve` end to end: a client reads the event stream while postures are fed on stdin.
//! Its frames must be `manus stream`'s for the same lines, a bad line must give a `badline`
//! event without stopping the stream, and a client that disconnects and reconnects (with
//! `Last-Event-ID`, as EventSource does) must resume where it left off. Prints the latency from
//! writing a line to receiving its frame (not asserted: no test asserts time).

mod support;

use std::io::{BufRead, BufReader, Read, Write};
use std::net::TcpStream;
use std::process::{Child, ChildStdin, Command, Stdio};
use std::time::{Duration, Instant};

struct Server {
    child: Child,
    stdin: ChildStdin,
    addr: String,
}

impl Drop for Server {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

fn start() -> Server {
    let mut child = Command::new(env!("CARGO_BIN_EXE_manus"))
        .args(["serve", "--port", "0"])
        .stdin(Stdio::piped())
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("manus serve starts");
    let stdin = child.stdin.take().unwrap();
    let mut err = BufReader::new(child.stderr.take().unwrap());
    let mut line = String::new();
    err.read_line(&mut line).unwrap();
    let addr = line
        .split("http://")
        .nth(1)
        .and_then(|r| r.split_whitespace().next())
        .unwrap_or_else(|| panic!("no address in {line:?}"))
        .to_string();
    // Keep reading stderr so that the server never blocks on it.
    std::thread::spawn(move || for _ in err.lines() {});
    Server { child, stdin, addr }
}

/// One server-sent event.
#[derive(Debug, Clone, PartialEq)]
struct Event {
    id: Option<u64>,
    kind: String,
    data: String,
}

struct Client {
    reader: BufReader<TcpStream>,
}

impl Client {
    fn connect(addr: &str, last_event: Option<u64>) -> Client {
        let mut s = TcpStream::connect(addr).unwrap();
        s.set_read_timeout(Some(Duration::from_secs(30))).unwrap();
        let resume = last_event.map_or(String::new(), |id| format!("Last-Event-ID: {id}\r\n"));
        write!(s, "GET /events HTTP/1.1\r\nHost: {addr}\r\n{resume}\r\n").unwrap();
        let mut reader = BufReader::new(s);
        let mut status = String::new();
        reader.read_line(&mut status).unwrap();
        assert!(status.starts_with("HTTP/1.1 200"), "{status}");
        loop {
            let mut h = String::new();
            reader.read_line(&mut h).unwrap();
            if h == "\r\n" {
                break;
            }
        }
        Client { reader }
    }

    /// The next event (comments and `retry` skipped).
    fn next(&mut self) -> Event {
        let mut e = Event {
            id: None,
            kind: "message".into(),
            data: String::new(),
        };
        loop {
            let mut line = String::new();
            let n = self.reader.read_line(&mut line).expect("an event in 30 s");
            assert!(n > 0, "the server closed the stream");
            let line = line.trim_end_matches('\n');
            if line.is_empty() {
                if !e.data.is_empty() {
                    return e;
                }
                continue;
            }
            if let Some(v) = line.strip_prefix("id: ") {
                e.id = v.parse().ok();
            } else if let Some(v) = line.strip_prefix("event: ") {
                e.kind = v.to_string();
            } else if let Some(v) = line.strip_prefix("data: ") {
                e.data.push_str(v);
            }
        }
    }

    fn next_frame(&mut self) -> Event {
        let e = self.next();
        assert_ne!(
            e.kind, "skipped",
            "a client that keeps up skipped frames: {e:?}"
        );
        e
    }
}

/// The text of JSON array `key` in `data` (`[...]` without brackets).
fn array<'a>(data: &'a str, key: &str) -> &'a str {
    let start = data.find(&format!("\"{key}\":[")).unwrap() + key.len() + 4;
    &data[start..start + data[start..].find(']').unwrap()]
}

/// Posture lines (radians) in the model's ranges.
fn postures(n: usize) -> Vec<String> {
    let model = manus::anatomy::default_model();
    (0..n)
        .map(|k| {
            let q: Vec<String> = model
                .joint_range()
                .iter()
                .enumerate()
                .map(|(j, [lo, hi])| {
                    let t = k as f64 / n as f64;
                    let x = 0.5 + 0.3 * (std::f64::consts::TAU * t + j as f64).sin();
                    format!("{:.9}", lo + (hi - lo) * x)
                })
                .collect();
            q.join(",")
        })
        .collect()
}

#[test]
fn frames_reach_the_browser_as_manus_stream_computes_them() {
    let mut server = start();
    // The page.
    let mut s = TcpStream::connect(&server.addr).unwrap();
    write!(s, "GET / HTTP/1.1\r\nHost: x\r\n\r\n").unwrap();
    let mut page = String::new();
    s.read_to_string(&mut page).unwrap();
    assert!(page.starts_with("HTTP/1.1 200"));
    assert!(page.contains("manus-data") && page.contains("\"live\":true"));

    let lines = postures(100);
    let bad = "0.1,0.2,not-a-number";
    let mut client = Client::connect(&server.addr, None);
    let mut frames: Vec<Event> = Vec::new();
    let mut latency = Vec::new();
    let send = |server: &mut Server, line: &str| {
        writeln!(server.stdin, "{line}").unwrap();
        server.stdin.flush().unwrap();
    };
    // 50 postures in lock step, timing each.
    for line in &lines[..50] {
        let t = Instant::now();
        send(&mut server, line);
        let e = client.next_frame();
        latency.push(t.elapsed());
        assert_eq!(e.kind, "frame", "{e:?}");
        frames.push(e);
    }
    // A bad line: said, and the stream goes on.
    send(&mut server, bad);
    let e = client.next_frame();
    assert_eq!(e.kind, "badline");
    assert!(
        e.data.contains("\"line\":51") && e.data.contains("not a number"),
        "{}",
        e.data
    );
    let last_seen = e.id.unwrap();
    // The client goes away; ten postures are computed meanwhile; it comes back and resumes.
    drop(client);
    for line in &lines[50..60] {
        send(&mut server, line);
    }
    let mut client = Client::connect(&server.addr, Some(last_seen));
    for _ in 50..60 {
        let e = client.next_frame();
        assert_eq!(e.kind, "frame");
        frames.push(e);
    }
    for line in &lines[60..] {
        let t = Instant::now();
        send(&mut server, line);
        frames.push(client.next_frame());
        latency.push(t.elapsed());
    }
    assert_eq!(frames.len(), 100);
    for (k, f) in frames.iter().enumerate() {
        assert!(
            f.data.starts_with(&format!("{{\"frame\":{k},")),
            "frame {k}: {}",
            &f.data[..40]
        );
    }

    // manus stream on the same input: the same forces and activations, digit for digit.
    let mut input: Vec<&str> = lines[..50].iter().map(String::as_str).collect();
    input.push(bad);
    input.extend(lines[50..].iter().map(String::as_str));
    let mut stream = Command::new(env!("CARGO_BIN_EXE_manus"))
        .arg("stream")
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    stream
        .stdin
        .take()
        .unwrap()
        .write_all((input.join("\n") + "\n").as_bytes())
        .unwrap();
    let out = stream.wait_with_output().unwrap();
    let text = String::from_utf8(out.stdout).unwrap();
    let rows: Vec<&str> = text
        .lines()
        .skip(1)
        .filter(|l| !l.starts_with("error,"))
        .collect();
    assert_eq!(rows.len(), 100);
    let n = manus::anatomy::default_model().n_muscles();
    for (row, f) in rows.iter().zip(&frames) {
        let fields: Vec<&str> = row.split(',').collect();
        assert_eq!(fields[4..4 + n].join(","), array(&f.data, "force"));
        assert_eq!(
            fields[4 + n..4 + 2 * n].join(","),
            array(&f.data, "activation")
        );
    }

    latency.sort();
    let us = |d: Duration| d.as_secs_f64() * 1e6;
    eprintln!(
        "manus serve: stdin line -> frame received by the client over {} frames: median {:.0} us, p90 {:.0} us, max {:.0} us",
        latency.len(),
        us(latency[latency.len() / 2]),
        us(latency[latency.len() * 9 / 10]),
        us(*latency.last().unwrap())
    );
}

#[test]
fn unknown_paths_and_methods_are_answered_not_hung() {
    let server = start();
    for (request, status) in [
        ("GET /nothing HTTP/1.1\r\n\r\n", "404"),
        ("POST / HTTP/1.1\r\n\r\n", "405"),
    ] {
        let mut s = TcpStream::connect(&server.addr).unwrap();
        s.set_read_timeout(Some(Duration::from_secs(30))).unwrap();
        s.write_all(request.as_bytes()).unwrap();
        let mut reply = String::new();
        s.read_to_string(&mut reply).unwrap();
        assert!(reply.starts_with(&format!("HTTP/1.1 {status}")), "{reply}");
    }
}

/// The live page in a real browser: headless Chromium opens `manus serve`'s page, 100 postures
/// are fed at 100 Hz, and the page (read over the DevTools protocol) must have received all 100
/// frames. Prints the latency the page measured from the server reading each line to the frame
/// being in the page. Skips with a message where no Chromium can be found.
#[test]
fn a_browser_receives_the_live_frames() {
    let Some(browser) = support::browser::chromium() else {
        eprintln!("{}", support::browser::SKIP);
        return;
    };
    let mut server = start();
    let mut page = support::browser::Page::open(&browser, &format!("http://{}/", server.addr));
    page.wait_for("!!(window.manusView && window.manusView.live().connected)");
    for line in postures(100) {
        writeln!(server.stdin, "{line}").unwrap();
        server.stdin.flush().unwrap();
        std::thread::sleep(Duration::from_millis(10));
    }
    page.wait_for("window.manusView.frames() === 100");
    let live = page.eval("window.manusView.live()");
    assert_eq!(live["received"], 100, "{live}");
    assert_eq!(live["skipped"], 0, "{live}");
    let l = &live["latency"];
    let ms = |k: &str| l[k].as_f64().unwrap();
    eprintln!(
        "manus serve -> Chromium: {} frames at 100 Hz, latency from reading the line to the frame in the page: median {:.2} ms, p90 {:.2} ms, max {:.2} ms",
        l["n"],
        ms("median_ms"),
        ms("p90_ms"),
        ms("max_ms")
    );
}
