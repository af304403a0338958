//! A simulated chain of servos that speaks Protocol 2.0 on the far end of a pseudo-terminal.
//!
//! The same [`Bus`] code that drives hardware talks to it. Because a pty delivers
//! bytes instantly whatever the baud rate, the device sleeps for the wire time of each packet and
//! for its Return Delay Time before answering. Faults can be injected: corrupted bytes at a rate
//! (from a seed), stalls, dropped answers and a closed port.

pub mod control_table;
mod plant;

pub use plant::{FirstOrderServos, ServoPlant, TICKS_PER_TURN, VELOCITY_UNIT_TICKS_PER_S};

use std::io::{ErrorKind, Read, Write};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex, MutexGuard};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serialport::{SerialPort, TTYPort};

use crate::bus::{Bus, BusConfig, wire_time};
use crate::error::{Error, Result, StatusError, StatusErrorKind};
use crate::packet::{BROADCAST_ID, Decoder, Packet, Request, Status};
use control_table as ct;

/// Faults the device injects.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Faults {
    /// Probability that each byte the device sends has one bit flipped.
    pub corrupt_tx: f64,
    /// Probability that each byte the device receives has one bit flipped.
    pub corrupt_rx: f64,
    /// Probability that each status packet the device sends has one bit flipped (on top of
    /// `corrupt_tx`): "1 % of packets corrupted" whatever their size.
    pub corrupt_packets: f64,
    /// Seed of the fault generator.
    pub seed: u64,
}

impl Default for Faults {
    fn default() -> Self {
        Faults {
            corrupt_tx: 0.0,
            corrupt_rx: 0.0,
            corrupt_packets: 0.0,
            seed: 0,
        }
    }
}

/// Settings of a simulated servo chain.
#[derive(Debug, Clone, PartialEq)]
pub struct DeviceConfig {
    /// IDs of the servos, in the order of the plant's axes.
    pub ids: Vec<u8>,
    /// Model Number reported (1200: XL330-M288).
    pub model: u16,
    /// Firmware Version reported.
    pub firmware: u8,
    /// Baud rate whose wire time is modelled.
    pub baud: u32,
    /// Initial Return Delay Time register (units of 2 µs).
    pub return_delay: u8,
    /// Initial Present Input Voltage in 0.1 V.
    pub input_voltage: u16,
    /// Injected faults.
    pub faults: Faults,
}

impl Default for DeviceConfig {
    /// Two XL330s, IDs 1 and 2, at 1 Mbps with a 500 µs return delay (the factory value).
    fn default() -> Self {
        DeviceConfig {
            ids: vec![1, 2],
            model: 1200,
            firmware: 52,
            baud: 1_000_000,
            return_delay: 250,
            input_voltage: 50,
            faults: Faults::default(),
        }
    }
}

/// Counters of the simulated device.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct DeviceStats {
    /// Valid instruction packets received.
    pub requests: u64,
    /// Status packets sent.
    pub replies: u64,
    /// Rejected incoming packets (bad CRC and the like).
    pub rejected: u64,
    /// Bytes corrupted on purpose, either way.
    pub corrupted_bytes: u64,
    /// Answers withheld by a stall or by [`DeviceHandle::drop_replies`].
    pub withheld: u64,
}

/// One simulated servo.
struct Servo {
    table: [u8; ct::SIZE],
    registered: Option<(u16, Vec<u8>)>,
    last_instruction: Instant,
}

impl Servo {
    fn new(id: u8, config: &DeviceConfig) -> Self {
        let mut table = [0u8; ct::SIZE];
        table[0..2].copy_from_slice(&config.model.to_le_bytes());
        table[ct::FIRMWARE_VERSION as usize] = config.firmware;
        table[ct::ID as usize] = id;
        table[ct::BAUD_RATE as usize] = 3;
        table[ct::RETURN_DELAY as usize] = config.return_delay;
        table[ct::OPERATING_MODE as usize] = 3;
        table[12] = 255;
        table[13] = 2;
        table[ct::MAX_POSITION_LIMIT as usize..][..4].copy_from_slice(&4095i32.to_le_bytes());
        table[ct::STATUS_RETURN_LEVEL as usize] = 2;
        table[ct::PRESENT_INPUT_VOLTAGE as usize..][..2]
            .copy_from_slice(&config.input_voltage.to_le_bytes());
        table[ct::PRESENT_TEMPERATURE as usize] = 30;
        Servo {
            table,
            registered: None,
            last_instruction: Instant::now(),
        }
    }

    fn get_i32(&self, address: u16) -> i32 {
        let a = usize::from(address);
        i32::from_le_bytes([
            self.table[a],
            self.table[a + 1],
            self.table[a + 2],
            self.table[a + 3],
        ])
    }

    fn torque(&self) -> bool {
        self.table[usize::from(ct::TORQUE_ENABLE)] != 0
    }
}

/// State shared between the device thread and its handle.
struct Shared<P> {
    servos: Vec<Servo>,
    plant: P,
    stats: DeviceStats,
    stall_until: Option<Instant>,
    drop_replies: u32,
    faults: Faults,
}

/// Controls a running simulated device; dropping it closes the port and stops the thread.
pub struct DeviceHandle<P: ServoPlant + 'static> {
    shared: Arc<Mutex<Shared<P>>>,
    closed: Arc<AtomicBool>,
    thread: Option<JoinHandle<()>>,
}

fn lock<P>(shared: &Mutex<Shared<P>>) -> MutexGuard<'_, Shared<P>> {
    // A panic in the device thread must not turn into a second panic in the test that reads it.
    shared
        .lock()
        .unwrap_or_else(|poisoned| poisoned.into_inner())
}

impl<P: ServoPlant + 'static> DeviceHandle<P> {
    /// Runs `f` on the plant (to read the simulated board's angles, say).
    pub fn with_plant<R>(&self, f: impl FnOnce(&mut P) -> R) -> R {
        f(&mut lock(&self.shared).plant)
    }

    /// A copy of the control table of servo `id`.
    pub fn table(&self, id: u8) -> Option<Vec<u8>> {
        let shared = lock(&self.shared);
        shared
            .servos
            .iter()
            .find(|s| s.table[usize::from(ct::ID)] == id)
            .map(|s| s.table.to_vec())
    }

    /// Counters so far.
    pub fn stats(&self) -> DeviceStats {
        lock(&self.shared).stats
    }

    /// The device stops answering for `duration` (instructions are read and ignored).
    pub fn stall_for(&self, duration: Duration) {
        lock(&self.shared).stall_until = Some(Instant::now() + duration);
    }

    /// The next `n` answers are not sent.
    pub fn drop_replies(&self, n: u32) {
        lock(&self.shared).drop_replies = n;
    }

    /// Changes the injected corruption rates.
    pub fn set_faults(&self, faults: Faults) {
        lock(&self.shared).faults = faults;
    }

    /// Sets Hardware Error Status bits of servo `id` (and its Alert bit in every answer).
    pub fn set_hardware_error(&self, id: u8, bits: u8) {
        let mut shared = lock(&self.shared);
        if let Some(servo) = shared
            .servos
            .iter_mut()
            .find(|s| s.table[usize::from(ct::ID)] == id)
        {
            servo.table[usize::from(ct::HARDWARE_ERROR_STATUS)] = bits;
        }
    }

    /// Closes the device's end of the link, as a pulled cable would.
    pub fn close_port(&self) {
        self.closed.store(true, Ordering::SeqCst);
    }

    /// True once the device thread has ended.
    pub fn is_finished(&self) -> bool {
        self.thread.as_ref().is_none_or(|t| t.is_finished())
    }
}

impl<P: ServoPlant + 'static> Drop for DeviceHandle<P> {
    fn drop(&mut self) {
        self.closed.store(true, Ordering::SeqCst);
        if let Some(thread) = self.thread.take() {
            let _ = thread.join();
        }
    }
}

/// Starts a simulated servo chain on `port` (the far end of the link), moving `plant`.
pub fn spawn<P: ServoPlant + 'static>(
    port: TTYPort,
    plant: P,
    config: DeviceConfig,
) -> Result<DeviceHandle<P>> {
    if config.ids.is_empty()
        || config
            .ids
            .iter()
            .any(|&id| id > crate::packet::MAX_SERVO_ID)
    {
        return Err(Error::Config(format!(
            "simulated servo IDs {:?}: need at least one, each 0-252",
            config.ids
        )));
    }
    if config.baud == 0 {
        return Err(Error::Config("simulated servo baud rate 0".into()));
    }
    let servos = config
        .ids
        .iter()
        .map(|&id| Servo::new(id, &config))
        .collect();
    let shared = Arc::new(Mutex::new(Shared {
        servos,
        plant,
        stats: DeviceStats::default(),
        stall_until: None,
        drop_replies: 0,
        faults: config.faults,
    }));
    let closed = Arc::new(AtomicBool::new(false));
    let mut device = Device {
        port,
        shared: Arc::clone(&shared),
        closed: Arc::clone(&closed),
        rng: ChaCha8Rng::seed_from_u64(config.faults.seed),
        baud: config.baud,
        decoder: Decoder::new(),
        last_advance: Instant::now(),
    };
    let thread = std::thread::Builder::new()
        .name("simulated-servos".into())
        .spawn(move || device.run())
        .map_err(|source| Error::Io {
            during: "starting the simulated servo thread",
            source,
        })?;
    Ok(DeviceHandle {
        shared,
        closed,
        thread: Some(thread),
    })
}

/// A [`Bus`] connected through a fresh pseudo-terminal to a simulated servo chain moving `plant`.
pub fn simulated_bus<P: ServoPlant + 'static>(
    plant: P,
    device: DeviceConfig,
    bus: BusConfig,
) -> Result<(Bus, DeviceHandle<P>)> {
    let (master, slave) = TTYPort::pair().map_err(|source| Error::Port {
        port: "pseudo-terminal pair".into(),
        source,
    })?;
    let handle = spawn(master, plant, device)?;
    let bus = Bus::new(Box::new(slave), "simulated servos (pty)", bus)?;
    Ok((bus, handle))
}

/// The device thread's own state.
struct Device<P> {
    port: TTYPort,
    shared: Arc<Mutex<Shared<P>>>,
    closed: Arc<AtomicBool>,
    rng: ChaCha8Rng,
    baud: u32,
    decoder: Decoder,
    last_advance: Instant,
}

/// Every bit position of a byte is equally likely to be hit.
fn corrupt(bytes: &mut [u8], rate: f64, rng: &mut ChaCha8Rng) -> u64 {
    if rate <= 0.0 {
        return 0;
    }
    let mut hits = 0;
    for byte in bytes {
        if rng.random_bool(rate.min(1.0)) {
            *byte ^= 1 << rng.random_range(0..8);
            hits += 1;
        }
    }
    hits
}

impl<P: ServoPlant + 'static> Device<P> {
    fn run(&mut self) {
        let mut buf = [0u8; 512];
        // A short poll keeps the plant advancing and the close flag checked while the line is idle.
        let _ = self.port.set_timeout(Duration::from_millis(1));
        while !self.closed.load(Ordering::SeqCst) {
            self.advance();
            match self.port.read(&mut buf) {
                Ok(0) => break,
                Ok(n) => {
                    let rate = lock(&self.shared).faults.corrupt_rx;
                    let hits = corrupt(&mut buf[..n], rate, &mut self.rng);
                    lock(&self.shared).stats.corrupted_bytes += hits;
                    self.decoder.push(&buf[..n]);
                    while let Some(item) = self.decoder.next_packet() {
                        match item {
                            Ok(packet) => {
                                if self.handle(&packet).is_err() {
                                    return;
                                }
                            }
                            Err(_) => lock(&self.shared).stats.rejected += 1,
                        }
                    }
                }
                Err(e) if e.kind() == ErrorKind::TimedOut || e.kind() == ErrorKind::Interrupted => {
                }
                // The host closed its end: nothing left to serve.
                Err(_) => break,
            }
        }
    }

    fn advance(&mut self) {
        let now = Instant::now();
        let dt = now - self.last_advance;
        self.last_advance = now;
        let mut guard = lock(&self.shared);
        let shared = &mut *guard;
        shared.plant.advance(dt);
        for (axis, servo) in shared.servos.iter_mut().enumerate() {
            let present = shared.plant.present_position(axis);
            let velocity = shared.plant.present_velocity(axis);
            let t = &mut servo.table;
            t[usize::from(ct::PRESENT_POSITION)..][..4].copy_from_slice(&present.to_le_bytes());
            t[usize::from(ct::PRESENT_VELOCITY)..][..4].copy_from_slice(&velocity.to_le_bytes());
            let hw = shared.plant.hardware_error(axis);
            if hw != 0 {
                t[usize::from(ct::HARDWARE_ERROR_STATUS)] |= hw;
            }
            // Bus Watchdog: with no instruction for too long the servo stops where it is.
            let watchdog = t[usize::from(ct::BUS_WATCHDOG)];
            if watchdog != 0
                && watchdog != 0xFF
                && now - servo.last_instruction > Duration::from_millis(20 * u64::from(watchdog))
            {
                t[usize::from(ct::BUS_WATCHDOG)] = 0xFF;
                shared.plant.set_goal(axis, present);
                t[usize::from(ct::GOAL_POSITION)..][..4].copy_from_slice(&present.to_le_bytes());
            }
        }
    }

    /// Serves one instruction packet; `Err` when the link is gone.
    fn handle(&mut self, packet: &Packet) -> std::io::Result<()> {
        let received_at = Instant::now();
        let encoded_len = packet.encode().map_or(0, |b| b.len());
        let request = Request::from_packet(packet);
        let mut replies: Vec<Status> = Vec::new();
        let mut return_delay = Duration::ZERO;
        {
            let mut guard = lock(&self.shared);
            let shared = &mut *guard;
            let index_of = |servos: &[Servo], id: u8| {
                servos
                    .iter()
                    .position(|s| s.table[usize::from(ct::ID)] == id)
            };
            let addressed: Vec<usize> = if packet.id == BROADCAST_ID {
                (0..shared.servos.len()).collect()
            } else {
                index_of(&shared.servos, packet.id).into_iter().collect()
            };
            if addressed.is_empty() {
                return Ok(());
            }
            shared.stats.requests += 1;
            for &i in &addressed {
                shared.servos[i].last_instruction = received_at;
            }
            match request {
                Err(_) if packet.id != BROADCAST_ID => {
                    let servo = &shared.servos[addressed[0]];
                    replies.push(answer(servo, Err(StatusErrorKind::Instruction)));
                }
                Err(_) => {}
                Ok(request) => {
                    replies = serve(shared, packet.id, &addressed, request);
                }
            }
            if let Some(first) = replies.first()
                && let Some(i) = index_of(&shared.servos, first.id)
            {
                return_delay = Duration::from_micros(
                    2 * u64::from(shared.servos[i].table[usize::from(ct::RETURN_DELAY)]),
                );
            }
            let stalled = shared.stall_until.is_some_and(|t| received_at < t);
            if stalled || (shared.drop_replies > 0 && !replies.is_empty()) {
                if !stalled {
                    shared.drop_replies -= 1;
                }
                shared.stats.withheld += replies.len() as u64;
                replies.clear();
            }
        }
        // The request took its wire time to arrive; the device answers only after the last byte.
        let mut due = received_at + wire_time(encoded_len, self.baud);
        for status in replies {
            let Ok(mut bytes) = status.to_packet().encode() else {
                continue;
            };
            due += return_delay + wire_time(bytes.len(), self.baud);
            let now = Instant::now();
            if due > now {
                std::thread::sleep(due - now);
            }
            let faults = lock(&self.shared).faults;
            let mut hits = corrupt(&mut bytes, faults.corrupt_tx, &mut self.rng);
            if faults.corrupt_packets > 0.0 && self.rng.random_bool(faults.corrupt_packets.min(1.0))
            {
                let bit = self.rng.random_range(0..bytes.len() * 8);
                bytes[bit / 8] ^= 1 << (bit % 8);
                hits += 1;
            }
            self.port.write_all(&bytes)?;
            let mut shared = lock(&self.shared);
            shared.stats.corrupted_bytes += hits;
            shared.stats.replies += 1;
        }
        Ok(())
    }
}

/// The status servo `servo` answers with: data or an instruction error, plus its alert bit.
fn answer(servo: &Servo, result: std::result::Result<Vec<u8>, StatusErrorKind>) -> Status {
    let alert = servo.table[usize::from(ct::HARDWARE_ERROR_STATUS)] != 0;
    let (kind, params) = match result {
        Ok(params) => (None, params),
        Err(kind) => (Some(kind), Vec::new()),
    };
    Status {
        id: servo.table[usize::from(ct::ID)],
        error: StatusError { alert, kind },
        params,
    }
}

fn read_table(
    servo: &Servo,
    address: u16,
    length: u16,
) -> std::result::Result<Vec<u8>, StatusErrorKind> {
    let (start, end) = (
        usize::from(address),
        usize::from(address) + usize::from(length),
    );
    if length == 0 || end > ct::SIZE {
        return Err(StatusErrorKind::Access);
    }
    Ok(servo.table[start..end].to_vec())
}

/// Writes `data` at `address` of servo `axis` with the checks a real servo makes.
fn write_table<P: ServoPlant>(
    shared: &mut Shared<P>,
    axis: usize,
    address: u16,
    data: &[u8],
) -> std::result::Result<(), StatusErrorKind> {
    let start = usize::from(address);
    let end = start + data.len();
    if data.is_empty() || end > ct::SIZE {
        return Err(StatusErrorKind::Access);
    }
    let servo = &shared.servos[axis];
    let mut a = address;
    while usize::from(a) < end {
        let Some(item) = ct::item_at(a) else {
            return Err(StatusErrorKind::Access);
        };
        if item.address != a || usize::from(item.address + item.size) > end {
            return Err(StatusErrorKind::DataLength);
        }
        match item.access {
            ct::Access::ReadOnly => return Err(StatusErrorKind::Access),
            ct::Access::Eeprom if servo.torque() => return Err(StatusErrorKind::Access),
            _ => {}
        }
        a += item.size;
    }
    let covers =
        |item: u16, size: usize| start <= usize::from(item) && usize::from(item) + size <= end;
    let value_at = |item: u16| {
        let o = usize::from(item) - start;
        i32::from_le_bytes([data[o], data[o + 1], data[o + 2], data[o + 3]])
    };
    if covers(ct::GOAL_POSITION, 4) {
        if servo.table[usize::from(ct::BUS_WATCHDOG)] == 0xFF {
            // After the watchdog fired, goals are refused until it is cleared.
            return Err(StatusErrorKind::DataRange);
        }
        let goal = value_at(ct::GOAL_POSITION);
        let (min, max) = (
            servo.get_i32(ct::MIN_POSITION_LIMIT),
            servo.get_i32(ct::MAX_POSITION_LIMIT),
        );
        if goal < min || goal > max {
            return Err(StatusErrorKind::DataLimit);
        }
    }
    if covers(ct::TORQUE_ENABLE, 1) && data[usize::from(ct::TORQUE_ENABLE) - start] > 1 {
        return Err(StatusErrorKind::DataRange);
    }
    if covers(ct::TORQUE_ENABLE, 1)
        && data[usize::from(ct::TORQUE_ENABLE) - start] == 1
        && servo.table[usize::from(ct::HARDWARE_ERROR_STATUS)] != 0
    {
        // A servo in shutdown keeps its torque off until rebooted.
        return Err(StatusErrorKind::ResultFail);
    }
    let servo = &mut shared.servos[axis];
    servo.table[start..end].copy_from_slice(data);
    if covers(ct::TORQUE_ENABLE, 1) {
        let on = servo.torque();
        shared.plant.set_torque(axis, on);
    }
    if covers(ct::GOAL_POSITION, 4) {
        shared.plant.set_goal(axis, value_at(ct::GOAL_POSITION));
    }
    Ok(())
}

/// Carries out a valid request for the addressed servos; returns the answers in sending order.
fn serve<P: ServoPlant>(
    shared: &mut Shared<P>,
    id: u8,
    addressed: &[usize],
    request: Request,
) -> Vec<Status> {
    let unicast = id != BROADCAST_ID;
    let level =
        |shared: &Shared<P>, i: usize| shared.servos[i].table[usize::from(ct::STATUS_RETURN_LEVEL)];
    let mut out = Vec::new();
    match request {
        Request::Ping => {
            for &i in addressed {
                let s = &shared.servos[i];
                out.push(answer(
                    s,
                    Ok(s.table[0..2].iter().copied().chain([s.table[6]]).collect()),
                ));
            }
        }
        Request::Read { address, length } if unicast => {
            let i = addressed[0];
            if level(shared, i) >= 1 {
                out.push(answer(
                    &shared.servos[i],
                    read_table(&shared.servos[i], address, length),
                ));
            }
        }
        Request::Write { address, data } if unicast => {
            let i = addressed[0];
            let result = write_table(shared, i, address, &data).map(|()| Vec::new());
            if level(shared, i) >= 2 {
                out.push(answer(&shared.servos[i], result));
            }
        }
        Request::RegWrite { address, data } => {
            for &i in addressed {
                shared.servos[i].registered = Some((address, data.clone()));
                shared.servos[i].table[usize::from(ct::REGISTERED_INSTRUCTION)] = 1;
                if unicast && level(shared, i) >= 2 {
                    out.push(answer(&shared.servos[i], Ok(Vec::new())));
                }
            }
        }
        Request::Action => {
            for &i in addressed {
                let result = match shared.servos[i].registered.take() {
                    Some((address, data)) => {
                        shared.servos[i].table[usize::from(ct::REGISTERED_INSTRUCTION)] = 0;
                        write_table(shared, i, address, &data).map(|()| Vec::new())
                    }
                    None => Err(StatusErrorKind::Instruction),
                };
                if unicast && level(shared, i) >= 2 {
                    out.push(answer(&shared.servos[i], result));
                }
            }
        }
        Request::Reboot | Request::FactoryReset(_) if unicast => {
            let i = addressed[0];
            // The answer goes out before the restart, as on the real servo.
            if level(shared, i) >= 2 {
                out.push(answer(&shared.servos[i], Ok(Vec::new())));
            }
            let servo = &mut shared.servos[i];
            let keep_id = servo.table[usize::from(ct::ID)];
            let keep_delay = servo.table[usize::from(ct::RETURN_DELAY)];
            if matches!(request, Request::Reboot) {
                servo.table[usize::from(ct::TORQUE_ENABLE)] = 0;
                servo.table[usize::from(ct::HARDWARE_ERROR_STATUS)] = 0;
                servo.table[usize::from(ct::BUS_WATCHDOG)] = 0;
                servo.registered = None;
            } else {
                let model = u16::from_le_bytes([servo.table[0], servo.table[1]]);
                let config = DeviceConfig {
                    model,
                    firmware: servo.table[6],
                    return_delay: 250,
                    input_voltage: u16::from_le_bytes([servo.table[144], servo.table[145]]),
                    ..DeviceConfig::default()
                };
                *servo = Servo::new(keep_id, &config);
                servo.table[usize::from(ct::RETURN_DELAY)] = keep_delay;
            }
            shared.plant.set_torque(i, false);
        }
        Request::ClearMultiTurn if unicast => {
            let i = addressed[0];
            if level(shared, i) >= 2 {
                out.push(answer(&shared.servos[i], Ok(Vec::new())));
            }
        }
        Request::SyncRead {
            address,
            length,
            ids,
        } if !unicast => {
            for want in ids {
                if let Some(&i) = addressed
                    .iter()
                    .find(|&&i| shared.servos[i].table[usize::from(ct::ID)] == want)
                {
                    out.push(answer(
                        &shared.servos[i],
                        read_table(&shared.servos[i], address, length),
                    ));
                }
            }
        }
        Request::SyncWrite {
            address, entries, ..
        } if !unicast => {
            for (want, data) in entries {
                if let Some(&i) = addressed
                    .iter()
                    .find(|&&i| shared.servos[i].table[usize::from(ct::ID)] == want)
                {
                    // No answer to a sync write; a refused write simply does not happen.
                    let _ = write_table(shared, i, address, &data);
                }
            }
        }
        Request::BulkRead(entries) if !unicast => {
            for entry in entries {
                if let Some(&i) = addressed
                    .iter()
                    .find(|&&i| shared.servos[i].table[usize::from(ct::ID)] == entry.id)
                {
                    out.push(answer(
                        &shared.servos[i],
                        read_table(&shared.servos[i], entry.address, entry.length),
                    ));
                }
            }
        }
        Request::BulkWrite(entries) if !unicast => {
            for entry in entries {
                if let Some(&i) = addressed
                    .iter()
                    .find(|&&i| shared.servos[i].table[usize::from(ct::ID)] == entry.id)
                {
                    let _ = write_table(shared, i, entry.address, &entry.data);
                }
            }
        }
        _ => {
            // A request sent to the wrong kind of address (a read to broadcast, a sync read to one ID).
            if unicast {
                out.push(answer(
                    &shared.servos[addressed[0]],
                    Err(StatusErrorKind::Instruction),
                ));
            }
        }
    }
    out
}

impl<P> Drop for Device<P> {
    fn drop(&mut self) {
        // Closing the master end hangs up the host's side at once.
        let _ = self.port.flush();
    }
}
