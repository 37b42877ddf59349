//! The floor of this DDS stack: a bare RustDDS ping-pong over loopback, in `dac bench loop`
//! beside the nodes' round trip and Cyclone's ddsperf. Two participants in this process, each
//! on a thread of its own, with the nodes' reliable QoS and the same RustDDS (vendored), each
//! waiting on its reader's events as the nodes do; no ROS layer, no serialisation beyond CDR of
//! a small struct, no node logic. A ping every 1/rate seconds; the round trip is timed at the
//! pinger, from write to the pong taken.

use anyhow::{Context, Result, bail};
use dac::ros::latency::{Latencies, Latency};
use rustdds::mio1::{Events, Interest, Poll, Token};
use rustdds::policy::{History, Reliability};
use rustdds::{
    DomainParticipant, DomainParticipantBuilder, QosPolicies, QosPolicyBuilder, TopicKind,
};
use serde::{Deserialize, Serialize};
use std::net::Ipv4Addr;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

/// A payload the size of a small observation.
#[derive(Debug, Serialize, Deserialize, Clone)]
struct Ping {
    seq: u64,
    data: [f32; 8],
}

/// How long either side waits for the other to appear, and for one answer.
const DISCOVERY: Duration = Duration::from_secs(20);
const ANSWER: Duration = Duration::from_secs(2);

/// `pings` round trips at `rate` Hz in `domain` (loopback only).
pub fn run(domain: u16, rate: f64, pings: u64) -> Result<Latency> {
    let stop = AtomicBool::new(false);
    std::thread::scope(|scope| {
        let ponger = scope.spawn(|| pong(domain, &stop));
        let measured = ping(domain, rate, pings);
        stop.store(true, Ordering::Relaxed);
        let answered = ponger
            .join()
            .map_err(|_| anyhow::anyhow!("the ponger panicked"))?;
        answered.and(measured)
    })
}

fn participant(domain: u16) -> Result<DomainParticipant> {
    DomainParticipantBuilder::new(domain)
        .with_only_networks([Ipv4Addr::LOCALHOST])
        .build()
        .context("cannot start a RustDDS participant")
}

fn qos() -> QosPolicies {
    QosPolicyBuilder::new()
        .reliability(Reliability::Reliable {
            max_blocking_time: rustdds::Duration::from_millis(100),
        })
        .history(History::KeepLast { depth: 10 })
        .build()
}

type Writer = rustdds::no_key::DataWriter<Ping>;
type Reader = rustdds::no_key::DataReader<Ping>;

/// A writer on `out`, a reader on `back`, and a poll woken by the reader.
fn endpoints(
    participant: &DomainParticipant,
    out: &str,
    back: &str,
) -> Result<(Writer, Reader, Poll)> {
    let qos = qos();
    let topic = |name: &str| {
        participant
            .create_topic(
                name.into(),
                "dac_bench::Ping".into(),
                &qos,
                TopicKind::NoKey,
            )
            .context("cannot create a topic")
    };
    let writer = participant
        .create_publisher(&qos)?
        .create_datawriter_no_key_cdr::<Ping>(&topic(out)?, None)?;
    let mut reader = participant
        .create_subscriber(&qos)?
        .create_datareader_no_key_cdr::<Ping>(&topic(back)?, None)?;
    let poll = Poll::new()?;
    poll.registry()
        .register(&mut reader, Token(0), Interest::READABLE)?;
    Ok((writer, reader, poll))
}

fn ping(domain: u16, rate: f64, pings: u64) -> Result<Latency> {
    let participant = participant(domain)?;
    let (writer, mut reader, mut poll) =
        endpoints(&participant, "dac_bench_ping", "dac_bench_pong")?;
    let mut events = Events::with_capacity(4);
    let period = Duration::from_secs_f64(1.0 / rate);
    // Ping until the ponger answers (discovery), then the measured ones.
    let started = Instant::now();
    let mut latencies = Latencies::default();
    let (mut seq, mut measured, mut answered_once) = (0u64, 0u64, false);
    let mut next = Instant::now();
    while measured < pings {
        std::thread::sleep(next.saturating_duration_since(Instant::now()));
        next += period;
        seq += 1;
        let sent = Instant::now();
        writer
            .write(
                Ping {
                    seq,
                    data: [0.5; 8],
                },
                None,
            )
            .map_err(|e| anyhow::anyhow!("cannot write a ping: {e:?}"))?;
        let deadline = sent
            + if answered_once {
                ANSWER
            } else {
                period.max(Duration::from_millis(50))
            };
        loop {
            let answer = reader
                .take_next_sample()
                .map_err(|e| anyhow::anyhow!("cannot take a pong: {e:?}"))?;
            match answer.map(|s| s.into_value().seq) {
                Some(s) if s == seq => {
                    if answered_once {
                        latencies.record(sent.elapsed());
                        measured += 1;
                    }
                    answered_once = true;
                    break;
                }
                Some(_) => continue, // an answer to an earlier ping, late
                None => {}
            }
            let now = Instant::now();
            if now >= deadline {
                if answered_once {
                    bail!("ping {seq} got no answer within {ANSWER:?}");
                }
                break;
            }
            poll.poll(&mut events, Some(deadline - now))?;
        }
        if !answered_once && started.elapsed() > DISCOVERY {
            bail!("no ponger within {DISCOVERY:?}");
        }
    }
    Ok(latencies.summary())
}

fn pong(domain: u16, stop: &AtomicBool) -> Result<()> {
    let participant = participant(domain)?;
    let (writer, mut reader, mut poll) =
        endpoints(&participant, "dac_bench_pong", "dac_bench_ping")?;
    let mut events = Events::with_capacity(4);
    while !stop.load(Ordering::Relaxed) {
        while let Some(sample) = reader
            .take_next_sample()
            .map_err(|e| anyhow::anyhow!("cannot take a ping: {e:?}"))?
        {
            writer
                .write(sample.into_value(), None)
                .map_err(|e| anyhow::anyhow!("cannot write a pong: {e:?}"))?;
        }
        poll.poll(&mut events, Some(Duration::from_millis(20)))?;
    }
    Ok(())
}
