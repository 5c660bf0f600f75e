//! The vehicle's transport: an I/O thread (a tokio current-thread runtime,
//! as the commander's driver has) that stamps each frame on arrival,
//! checks CRC and signature, and hands good frames to the simulation
//! thread; outgoing messages are numbered and signed here. A radio's
//! latency, when given, holds each frame that long in either direction.

use std::collections::VecDeque;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use drivers::mavlink::framing::{encode, Deframer, RxCounts};
use drivers::mavlink::link::{LinkError, LinkUrl, Transport};
use mavlink::dialects::common::MavMessage;
use mavlink::{MavHeader, SigningConfig, SigningData};
use tokio::sync::mpsc;

/// One good frame, stamped when it arrived (after the radio's latency).
#[derive(Debug, Clone)]
pub struct Inbound {
    pub at: Instant,
    /// The sender's system and component.
    pub from: (u8, u8),
    pub message: MavMessage,
}

#[derive(Debug)]
pub enum Outbound {
    /// A message from the vehicle (system, component).
    Message(u8, u8, Box<MavMessage>),
    /// Bytes as they are (bad input for tests).
    Raw(Vec<u8>),
}

/// What the receive side saw.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct IoCounts {
    pub rx: RxCounts,
    /// Datagrams from someone other than the peer the vehicle talks to.
    pub stray_datagrams: u64,
    pub send_errors: u64,
}

#[derive(Debug)]
pub struct Endpoint {
    pub rx: std::sync::mpsc::Receiver<Inbound>,
    pub tx: mpsc::UnboundedSender<Outbound>,
    pub counts: Arc<Mutex<IoCounts>>,
    _thread: std::thread::JoinHandle<()>,
}

fn lock<T>(m: &Mutex<T>) -> std::sync::MutexGuard<'_, T> {
    match m.lock() {
        Ok(g) => g,
        Err(p) => p.into_inner(),
    }
}

impl Endpoint {
    /// Opens the transport (`bind`: the local address for `udpout`) and
    /// starts the I/O thread; `latency`: each way.
    pub fn open(
        url: &LinkUrl,
        bind: Option<&str>,
        signing_key: Option<[u8; 32]>,
        latency: Duration,
    ) -> Result<Endpoint, LinkError> {
        let rt = tokio::runtime::Builder::new_current_thread()
            .enable_all()
            .build()?;
        let transport = rt.block_on(Transport::open_from(url, bind))?;
        let (in_tx, in_rx) = std::sync::mpsc::channel();
        let (out_tx, out_rx) = mpsc::unbounded_channel();
        let counts = Arc::new(Mutex::new(IoCounts::default()));
        // Sign what goes out, refuse unsigned frames coming in (as PX4 with
        // signing enabled does, safety-critical messages aside).
        let signing =
            signing_key.map(|k| SigningData::from_config(SigningConfig::new(k, 0, true, false)));
        let io = Io {
            counts: counts.clone(),
            signing,
            seq: 0,
            latency,
            held_in: VecDeque::new(),
            held_out: VecDeque::new(),
        };
        let thread = std::thread::Builder::new()
            .name("sim-px4-io".into())
            .spawn(move || rt.block_on(io.run(transport, in_tx, out_rx)))?;
        Ok(Endpoint {
            rx: in_rx,
            tx: out_tx,
            counts,
            _thread: thread,
        })
    }

    pub fn send(&self, m: Outbound) {
        // A closed channel means the I/O thread ended; it said why.
        let _ = self.tx.send(m);
    }

    pub fn counts(&self) -> IoCounts {
        *lock(&self.counts)
    }
}

struct Io {
    counts: Arc<Mutex<IoCounts>>,
    signing: Option<SigningData>,
    seq: u8,
    latency: Duration,
    /// Frames on the radio, each with when it lands.
    held_in: VecDeque<(Instant, Inbound)>,
    held_out: VecDeque<(Instant, Vec<u8>)>,
}

/// When the first of two queues is due.
fn first_due<T, U>(a: &VecDeque<(Instant, T)>, b: &VecDeque<(Instant, U)>) -> Option<Instant> {
    match (a.front().map(|x| x.0), b.front().map(|x| x.0)) {
        (Some(x), Some(y)) => Some(x.min(y)),
        (x, y) => x.or(y),
    }
}

impl Io {
    async fn run(
        mut self,
        mut t: Transport,
        to_sim: std::sync::mpsc::Sender<Inbound>,
        mut from_sim: mpsc::UnboundedReceiver<Outbound>,
    ) {
        let mut deframer = Deframer::default();
        let mut buf = vec![0u8; 4096];
        loop {
            let due = first_due(&self.held_in, &self.held_out);
            tokio::select! {
                out = from_sim.recv() => match out {
                    Some(o) => {
                        let bytes = self.encode(o);
                        self.held_out.push_back((Instant::now() + self.latency, bytes));
                    }
                    None => return, // the vehicle was dropped
                },
                r = t.recv(&mut buf) => match r {
                    Ok((n, from, from_peer)) => {
                        let at = Instant::now() + self.latency;
                        if let (Some(addr), false) = (from, from_peer) {
                            // udpin: the first sender is the vehicle's peer.
                            if !t.lock_peer(addr) {
                                lock(&self.counts).stray_datagrams += 1;
                                continue;
                            }
                            tracing::info!(%addr, "simulated PX4: talking to the first sender");
                        }
                        deframer.push(buf.get(..n).unwrap_or(&[]));
                        while let Some((h, message)) = deframer.next(self.signing.as_ref()) {
                            let from = (u8::try_from(h.system_id).unwrap_or(0), h.component_id);
                            self.held_in.push_back((at, Inbound { at, from, message }));
                        }
                        lock(&self.counts).rx = deframer.counts;
                    }
                    Err(e) => {
                        tracing::error!(error = %e, "simulated PX4: link failed");
                        tokio::time::sleep(Duration::from_millis(100)).await;
                    }
                },
                () = async {
                    match due {
                        Some(d) => tokio::time::sleep_until(d.into()).await,
                        None => std::future::pending::<()>().await,
                    }
                } => {}
            }
            if !self.land(&mut t, &to_sim).await {
                return;
            }
        }
    }

    /// Delivers and sends what the radio has carried; `false` when the
    /// simulation thread is gone.
    async fn land(&mut self, t: &mut Transport, to_sim: &std::sync::mpsc::Sender<Inbound>) -> bool {
        let now = Instant::now();
        while self.held_in.front().is_some_and(|(d, _)| *d <= now) {
            if let Some((_, m)) = self.held_in.pop_front() {
                if to_sim.send(m).is_err() {
                    return false;
                }
            }
        }
        while self.held_out.front().is_some_and(|(d, _)| *d <= now) {
            if let Some((_, bytes)) = self.held_out.pop_front() {
                self.send(t, &bytes).await;
            }
        }
        true
    }

    fn encode(&mut self, o: Outbound) -> Vec<u8> {
        match o {
            Outbound::Message(sys, comp, m) => {
                self.seq = self.seq.wrapping_add(1);
                let h = MavHeader {
                    system_id: u32::from(sys),
                    component_id: comp,
                    sequence: self.seq,
                };
                encode(h, &m, self.signing.as_ref())
            }
            Outbound::Raw(b) => b,
        }
    }

    async fn send(&mut self, t: &mut Transport, bytes: &[u8]) {
        match t.send(bytes).await {
            Ok(()) | Err(LinkError::NoPeer) => {}
            Err(e) => {
                let mut c = lock(&self.counts);
                c.send_errors += 1;
                if c.send_errors.is_power_of_two() {
                    tracing::warn!(error = %e, errors = c.send_errors, "simulated PX4: send failed");
                }
            }
        }
    }
}
