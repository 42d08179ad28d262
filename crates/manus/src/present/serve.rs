//! `manus serve`: the 3D view (`manus::output::view`) over HTTP, with each frame pushed to the browser
//! as it is computed from postures read in `manus stream`'s format.
//!
//! - `GET /` is the page (the model; no frames). `GET /events` is a stream of server-sent
//!   events: `frame` (the frame's JSON: `view::frame_json`), `badline` (a line that could not be
//!   used: its number and the reason; the stream goes on), `skipped` (how many frames this
//!   client has missed because it fell behind). Every event has an id.
//! - The computation never waits for a browser: it appends each event to a ring of the last
//!   [`RING`] events and wakes the clients. Each client has its own thread, which sends what
//!   it has not sent yet; one more than [`CATCH_UP`] events behind (a slow browser or network),
//!   it jumps to the newest event and is told how many it skipped. So a slow browser gets the
//!   latest frame, not a growing queue, and memory is bounded by the ring, whatever the number
//!   of clients.
//! - A browser that reconnects sends `Last-Event-ID` (EventSource does so by itself): it resumes
//!   after that event if the ring still holds it, else at the newest. A client that goes away
//!   ends its thread only.
//! - It listens on 127.0.0.1 unless told otherwise: there is no authentication and no
//!   encryption (README, "manus serve").

use std::collections::VecDeque;
use std::io::{BufRead, Read, Write};
use std::net::{SocketAddr, TcpListener, TcpStream};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Arc, Condvar, Mutex};
use std::time::Duration;

use crate::anatomy::Model;
use crate::output::view::Geometry;
use crate::sim::simulate::SimConfig;
use crate::sim::stream::Stream;

/// Events the server keeps for clients that fall behind or reconnect.
pub const RING: usize = 1024;
/// How far behind a client may be before it skips to the newest event.
pub const CATCH_UP: u64 = 64;
/// Clients served at once; more are told to come back later (503).
pub const MAX_CLIENTS: usize = 32;

/// How `manus serve` runs.
#[derive(Debug, Clone)]
pub struct Setup {
    pub bind: String,
    pub port: u16,
    /// Frames per second of the input.
    pub rate: f64,
    pub config: SimConfig,
    pub loads: Option<crate::input::loads::Loads>,
}

/// The last events and how to wait for the next.
#[derive(Debug, Default)]
struct Hub {
    state: Mutex<HubState>,
    wake: Condvar,
}

#[derive(Debug, Default)]
struct HubState {
    /// (id, the event's text), oldest first; ids count from 1.
    events: VecDeque<(u64, Arc<str>)>,
    last_id: u64,
}

impl HubState {
    /// The events a client that has sent up to id `sent` gets next, into `out`: all it has
    /// not sent, or, when it is more than [`CATCH_UP`] behind, the newest alone. Moves `sent`
    /// on and returns how many were skipped.
    fn next_batch(&self, sent: &mut u64, out: &mut Vec<Arc<str>>) -> u64 {
        let mut skipped = 0;
        if self.last_id > *sent + CATCH_UP {
            skipped = self.last_id - 1 - *sent;
            *sent = self.last_id - 1;
        }
        out.clear();
        out.extend(
            self.events
                .iter()
                .filter(|(id, _)| *id > *sent)
                .map(|(_, e)| Arc::clone(e)),
        );
        *sent = self.last_id;
        skipped
    }
}

impl Hub {
    fn publish(&self, kind: &str, data: &str) {
        let mut s = self.state.lock().unwrap_or_else(|e| e.into_inner());
        s.last_id += 1;
        let text: Arc<str> = format!("id: {}\nevent: {kind}\ndata: {data}\n\n", s.last_id).into();
        let id = s.last_id;
        s.events.push_back((id, text));
        if s.events.len() > RING {
            s.events.pop_front();
        }
        drop(s);
        self.wake.notify_all();
    }
}

/// A running server: its address and the thread that accepts clients.
#[derive(Debug)]
pub struct Server {
    pub addr: SocketAddr,
    hub: Arc<Hub>,
}

/// Starts listening and serving the page of `model` (clients are served on their own threads).
pub fn start(model: Arc<Model>, bind: &str, port: u16) -> Result<Server, crate::Error> {
    let listener = TcpListener::bind((bind, port)).map_err(|e| {
        crate::Error::invalid_value(
            "--bind/--port",
            format!("cannot listen on {bind}:{port}: {e}"),
        )
    })?;
    let addr = listener.local_addr().map_err(|e| {
        crate::Error::invalid_value("--bind/--port", format!("no local address: {e}"))
    })?;
    let page: Arc<str> =
        crate::output::view::live_page(&format!("manus serve: {}", model.name()), model).into();
    let hub = Arc::new(Hub::default());
    let clients = Arc::new(AtomicUsize::new(0));
    {
        let hub = Arc::clone(&hub);
        std::thread::spawn(move || {
            for conn in listener.incoming() {
                let Ok(conn) = conn else { continue };
                let (hub, page, clients) =
                    (Arc::clone(&hub), Arc::clone(&page), Arc::clone(&clients));
                std::thread::spawn(move || {
                    let n = clients.fetch_add(1, Ordering::SeqCst);
                    let _ = serve_client(conn, &hub, &page, n >= MAX_CLIENTS);
                    clients.fetch_sub(1, Ordering::SeqCst);
                });
            }
        });
    }
    Ok(Server { addr, hub })
}

/// `manus serve`: starts the server, prints its address, computes a frame per input line and
/// publishes it; after the input ends it goes on serving until the process is stopped.
pub fn run(model: Arc<Model>, setup: Setup, input: impl BufRead) -> Result<(), crate::Error> {
    let server = start(Arc::clone(&model), &setup.bind, setup.port)?;
    eprintln!(
        "manus serve: http://{} (postures on stdin, as for `manus stream`; Ctrl-C to stop)",
        server.addr
    );
    let lines = server.feed(model, setup, input)?;
    eprintln!("manus serve: input ended after {lines} lines; still serving (Ctrl-C to stop)");
    loop {
        std::thread::park();
    }
}

impl Server {
    /// Computes and publishes a frame per line of `input` until it ends; returns the number
    /// of lines read.
    pub fn feed(
        &self,
        model: Arc<Model>,
        setup: Setup,
        mut input: impl BufRead,
    ) -> Result<usize, crate::Error> {
        let mut stream = Stream::new(Arc::clone(&model), setup.config, setup.rate)?;
        if let Some(l) = setup.loads {
            stream = stream.with_loads(l);
        }
        let mut geometry = Geometry::new(model);
        let mut bytes = Vec::new();
        let mut lines = 0;
        loop {
            bytes.clear();
            let n = input
                .read_until(b'\n', &mut bytes)
                .map_err(|e| crate::Error::Stream(crate::sim::stream::StreamError::Io(e)))?;
            if n == 0 {
                return Ok(lines);
            }
            lines += 1;
            let read_at_ms = std::time::SystemTime::now()
                .duration_since(std::time::UNIX_EPOCH)
                .map_or(0.0, |d| d.as_secs_f64() * 1e3);
            let number = stream.frames();
            let bad = |message: &str| {
                serde_json::json!({ "line": lines, "message": message }).to_string()
            };
            let Ok(text) = std::str::from_utf8(&bytes) else {
                self.hub
                    .publish("badline", &bad("the line is not UTF-8 text"));
                continue;
            };
            match stream.step_line(text) {
                None => {}
                Some(Ok(f)) => {
                    let status = f.status.name();
                    let json = crate::output::view::frame_json(
                        &mut geometry,
                        number,
                        status,
                        read_at_ms,
                        f,
                    );
                    self.hub.publish("frame", &json);
                }
                Some(Err(message)) => self.hub.publish("badline", &bad(&message)),
            }
        }
    }
}

/// One HTTP request: the page, the event stream, or an error status.
fn serve_client(mut conn: TcpStream, hub: &Hub, page: &str, busy: bool) -> std::io::Result<()> {
    conn.set_read_timeout(Some(Duration::from_secs(10)))?;
    // A client that stops reading is dropped after half a minute instead of holding a thread.
    conn.set_write_timeout(Some(Duration::from_secs(30)))?;
    conn.set_nodelay(true)?;
    // The request head (at most 16 kB).
    let mut head = Vec::new();
    let mut buf = [0u8; 1024];
    while !head.windows(4).any(|w| w == b"\r\n\r\n") {
        let n = conn.read(&mut buf)?;
        if n == 0 || head.len() > 16 * 1024 {
            return Ok(());
        }
        head.extend_from_slice(&buf[..n]);
    }
    let head = String::from_utf8_lossy(&head);
    let mut lines = head.lines();
    let request = lines.next().unwrap_or("");
    let mut parts = request.split_whitespace();
    let (method, target) = (parts.next().unwrap_or(""), parts.next().unwrap_or(""));
    let last_event: Option<u64> = lines
        .filter_map(|l| l.split_once(':'))
        .find(|(k, _)| k.trim().eq_ignore_ascii_case("last-event-id"))
        .and_then(|(_, v)| v.trim().parse().ok());
    let path = target.split('?').next().unwrap_or("");
    let reply = |conn: &mut TcpStream, status: &str, kind: &str, body: &str| {
        write!(
            conn,
            "HTTP/1.1 {status}\r\nContent-Type: {kind}\r\nContent-Length: {}\r\nCache-Control: no-store\r\nConnection: close\r\n\r\n{body}",
            body.len()
        )
    };
    if busy {
        return reply(
            &mut conn,
            "503 Service Unavailable",
            "text/plain",
            "too many clients\n",
        );
    }
    if method != "GET" {
        return reply(
            &mut conn,
            "405 Method Not Allowed",
            "text/plain",
            "only GET\n",
        );
    }
    match path {
        "/" | "/index.html" => reply(&mut conn, "200 OK", "text/html; charset=utf-8", page),
        "/events" => events(conn, hub, last_event),
        _ => reply(
            &mut conn,
            "404 Not Found",
            "text/plain",
            "not found: try /\n",
        ),
    }
}

/// The event stream of one client (see the module docs for who gets what).
fn events(mut conn: TcpStream, hub: &Hub, last_event: Option<u64>) -> std::io::Result<()> {
    conn.write_all(
        b"HTTP/1.1 200 OK\r\nContent-Type: text/event-stream\r\nCache-Control: no-store\r\nConnection: keep-alive\r\n\r\nretry: 1000\n\n",
    )?;
    // Where to start: after the client's last event if the ring still holds it; a new client
    // gets the newest event (or everything from the first, if the ring holds all of them).
    let mut sent = {
        let s = hub.state.lock().unwrap_or_else(|e| e.into_inner());
        let oldest = s.events.front().map_or(s.last_id + 1, |(id, _)| *id);
        match last_event {
            Some(id) if id + 1 >= oldest && id <= s.last_id => id,
            _ if oldest == 1 => 0,
            _ => s.last_id.saturating_sub(1),
        }
    };
    let mut out: Vec<Arc<str>> = Vec::new();
    loop {
        let skipped;
        {
            let mut s = hub.state.lock().unwrap_or_else(|e| e.into_inner());
            while s.last_id <= sent {
                let (next, timeout) = hub
                    .wake
                    .wait_timeout(s, Duration::from_secs(15))
                    .unwrap_or_else(|e| e.into_inner());
                s = next;
                if timeout.timed_out() && s.last_id <= sent {
                    break;
                }
            }
            skipped = s.next_batch(&mut sent, &mut out);
        }
        if skipped > 0 {
            write!(conn, "event: skipped\ndata: {{\"skipped\":{skipped}}}\n\n")?;
        }
        if out.is_empty() {
            // A comment keeps the connection open through proxies and finds a closed one.
            conn.write_all(b": waiting\n\n")?;
        }
        for e in &out {
            conn.write_all(e.as_bytes())?;
        }
        conn.flush()?;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_client_behind_gets_what_it_missed_or_only_the_newest() {
        let hub = Hub::default();
        for k in 0..10 {
            hub.publish("frame", &k.to_string());
        }
        let s = hub.state.lock().unwrap();
        let (mut sent, mut out) = (3, Vec::new());
        assert_eq!(s.next_batch(&mut sent, &mut out), 0);
        assert_eq!(out.len(), 7);
        assert!(out[0].starts_with("id: 4\n"));
        assert_eq!(sent, 10);
        assert_eq!(s.next_batch(&mut sent, &mut out), 0);
        assert!(out.is_empty());
        drop(s);
        // Far behind: the newest only, and the count of the rest.
        for k in 0..200 {
            hub.publish("frame", &k.to_string());
        }
        let s = hub.state.lock().unwrap();
        assert_eq!(s.next_batch(&mut sent, &mut out), 199);
        assert_eq!(out.len(), 1);
        assert!(out[0].starts_with("id: 210\n"));
    }

    #[test]
    fn the_ring_holds_the_last_events_only() {
        let hub = Hub::default();
        for k in 0..(RING + 5) {
            hub.publish("frame", &k.to_string());
        }
        let s = hub.state.lock().unwrap();
        assert_eq!(s.events.len(), RING);
        assert_eq!(s.events.front().unwrap().0, 6);
    }
}
