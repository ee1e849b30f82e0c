//! The userspace link emulator's own check (root, /dev/net/tun): UDP probes between two host namespaces
//! across the relay show the configured loss and delay within statistical tolerance, and the relay's
//! counters agree with what the probes saw.

use aeris_sitl::linkemu::{in_netns, Hosts, Impairment, LinkEmulator};
use std::collections::HashMap;
use std::net::UdpSocket;
use std::time::{Duration, Instant};

fn sockets(hosts: &Hosts, emu: &LinkEmulator) -> (UdpSocket, UdpSocket, String) {
    let to = format!("{}:9000", emu.addresses[1]);
    let (rx_addr, tx_addr) = (to.clone(), format!("{}:0", emu.addresses[0]));
    let rx = in_netns(&hosts.names[1], move || UdpSocket::bind(rx_addr)).unwrap().unwrap();
    let tx = in_netns(&hosts.names[0], move || UdpSocket::bind(tx_addr)).unwrap().unwrap();
    rx.set_read_timeout(Some(Duration::from_millis(300))).unwrap();
    // Until ARP has resolved and one probe has crossed, nothing is measured.
    let deadline = Instant::now() + Duration::from_secs(10);
    let mut buf = [0u8; 8];
    loop {
        tx.send_to(&u64::MAX.to_le_bytes(), &to).unwrap();
        if rx.recv(&mut buf).is_ok() || Instant::now() > deadline {
            break;
        }
    }
    while rx.recv(&mut buf).is_ok() {}
    (tx, rx, to)
}

/// Sends `n` probes `gap` apart and returns each received probe's one-way delay, by sequence number.
fn probe(tx: &UdpSocket, rx: &UdpSocket, to: &str, n: u64, gap: Duration) -> HashMap<u64, Duration> {
    let rx = rx.try_clone().unwrap();
    let receiver = std::thread::spawn(move || {
        let mut arrivals = HashMap::new();
        let mut buf = [0u8; 8];
        while let Ok(len) = rx.recv(&mut buf) {
            if len == 8 {
                arrivals.insert(u64::from_le_bytes(buf), Instant::now());
            }
        }
        arrivals
    });
    let mut sent = HashMap::new();
    let start = Instant::now();
    for seq in 0..n {
        let at = start + gap * seq as u32;
        if let Some(wait) = at.checked_duration_since(Instant::now()) {
            std::thread::sleep(wait);
        }
        sent.insert(seq, Instant::now());
        tx.send_to(&seq.to_le_bytes(), to).unwrap();
    }
    let arrivals = receiver.join().unwrap();
    arrivals.into_iter().filter_map(|(seq, at)| sent.get(&seq).map(|s| (seq, at.duration_since(*s)))).collect()
}

#[test]
fn configured_loss_and_delay_are_what_the_probes_see() {
    let hosts = Hosts::new("lk", 2).unwrap();
    let emu = LinkEmulator::start(&hosts.names, 1, 42).unwrap();
    let (tx, rx, to) = sockets(&hosts, &emu);

    // 10% independent loss on frames reaching host 1: 2,000 probes.
    let (_, before) = emu.counters(1);
    emu.set(1, None, Some(Impairment { loss: 0.10, ..Default::default() }));
    let got = probe(&tx, &rx, &to, 2000, Duration::from_micros(500));
    let loss = 1.0 - got.len() as f64 / 2000.0;
    let (_, after) = emu.counters(1);
    println!(
        "loss: configured 10%, measured {:.2}% ({} of 2000 arrived); relay dropped {} of {} frames",
        100.0 * loss,
        got.len(),
        after.dropped - before.dropped,
        after.frames_in - before.frames_in
    );
    assert!((0.08..=0.12).contains(&loss), "measured loss {loss}");
    // The relay also carries a few frames that are not probes (ARP): its drops are the probes' losses
    // plus at most those.
    let (dropped, lost) = (after.dropped - before.dropped, 2000 - got.len() as u64);
    let others = after.frames_in - before.frames_in - 2000;
    assert!(
        (lost..=lost + others).contains(&dropped),
        "relay dropped {dropped}, probes lost {lost}, {others} other frames"
    );

    // 50 ms ± 10 ms delay (normal jitter, reordering allowed): 1,000 probes.
    emu.set(
        1,
        None,
        Some(Impairment {
            delay: Duration::from_millis(50),
            jitter: Duration::from_millis(10),
            reorder: true,
            ..Default::default()
        }),
    );
    let got = probe(&tx, &rx, &to, 1000, Duration::from_millis(1));
    let ms: Vec<f64> = got.values().map(|d| d.as_secs_f64() * 1e3).collect();
    let mean = ms.iter().sum::<f64>() / ms.len() as f64;
    let std = (ms.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (ms.len() - 1) as f64).sqrt();
    println!("delay: configured 50 ± 10 ms, measured mean {mean:.2} ms, std {std:.2} ms over {} probes", ms.len());
    assert_eq!(ms.len(), 1000, "delay alone loses nothing");
    assert!((mean - 50.0).abs() <= 3.0, "mean delay {mean}");
    assert!((7.0..=13.0).contains(&std), "jitter std {std}");

    // A blackout of 0.3 s from now drops every frame in it, and the link comes back.
    emu.set(
        1,
        None,
        Some(Impairment { blackouts: vec![(Duration::ZERO, Duration::from_millis(300))], ..Default::default() }),
    );
    let during = probe(&tx, &rx, &to, 100, Duration::from_millis(1));
    std::thread::sleep(Duration::from_millis(300));
    let later = probe(&tx, &rx, &to, 100, Duration::from_millis(1));
    println!("blackout: {} of 100 during, {} of 100 after", during.len(), later.len());
    assert_eq!((during.len(), later.len()), (0, 100));
}
