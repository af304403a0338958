//! A Protocol 2.0 client over a serial port: one instruction out, its status packets back.
//!
//! Each exchange flushes stale input, sends, then reads until the expected status arrives or a
//! deadline computed from the baud rate, the bytes on the wire, the servo's return delay and the
//! adapter's latency passes. Packets from other IDs are skipped. Failures that noise can cause
//! (no answer, a corrupt answer, a servo that saw a corrupt instruction) are retried as the
//! [`RetryPolicy`] says; the rest are returned at once.

use std::collections::BTreeSet;
use std::io::{ErrorKind, Read, Write};
use std::time::{Duration, Instant};

use serialport::{ClearBuffer, SerialPort};

use crate::device::control_table as ct;
use crate::error::{Error, HardwareError, PacketError, Result, StatusErrorKind};
use crate::packet::{
    Decoder, FactoryResetMode, Instruction, OVERHEAD, Packet, PingInfo, Request, Status,
};

/// How often an exchange is tried again after a failure noise can cause.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RetryPolicy {
    /// Tries in all, the first included (at least 1).
    pub attempts: u32,
    /// Retry when no status packet arrived in time.
    pub on_timeout: bool,
    /// Retry when only corrupt bytes arrived, or the servo reported a CRC error.
    pub on_corrupt: bool,
}

impl Default for RetryPolicy {
    /// Three tries for timeouts and corruption: a lost packet at 60 Hz costs one retry, not a game.
    fn default() -> Self {
        RetryPolicy {
            attempts: 3,
            on_timeout: true,
            on_corrupt: true,
        }
    }
}

/// Settings of a [`Bus`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BusConfig {
    /// Baud rate of the line (1 Mbps for the XL330 set-up).
    pub baud: u32,
    /// Delay the USB adapter adds each way (an FTDI latency timer, 1–16 ms; set the adapter's
    /// to 1 ms for a 60 Hz loop, which [`Bus::open`] checks on Linux).
    pub latency: Duration,
    /// The servos' Return Delay Time (address 9; 2 µs units on the servo).
    pub return_delay: Duration,
    /// Extra time allowed on top of the computed one.
    pub margin: Duration,
    /// What to retry.
    pub retry: RetryPolicy,
}

impl Default for BusConfig {
    fn default() -> Self {
        BusConfig {
            baud: 1_000_000,
            latency: Duration::from_millis(4),
            return_delay: Duration::from_micros(500),
            margin: Duration::from_millis(2),
            retry: RetryPolicy::default(),
        }
    }
}

/// Counters of what happened on a bus, for logs and for tests.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct BusStats {
    /// Instruction packets sent (retries included).
    pub sent: u64,
    /// Status packets accepted.
    pub received: u64,
    /// Exchanges tried again.
    pub retries: u64,
    /// Exchanges that saw no status packet in time.
    pub timeouts: u64,
    /// Rejected packet candidates (bad CRC, length, ...).
    pub corrupt: u64,
    /// Valid packets skipped because they were not the awaited answer.
    pub skipped: u64,
}

/// Time for `bytes` at `baud` with 10 bits per byte (start, 8 data, stop).
pub fn wire_time(bytes: usize, baud: u32) -> Duration {
    Duration::from_secs_f64(bytes as f64 * 10.0 / f64::from(baud.max(1)))
}

/// A Dynamixel Protocol 2.0 bus.
///
/// Servos whose torque this bus turned on are turned off again when it is dropped.
pub struct Bus {
    port: Box<dyn SerialPort>,
    name: String,
    config: BusConfig,
    decoder: Decoder,
    stats: BusStats,
    torque_on: BTreeSet<u8>,
    scratch: Vec<u8>,
}

impl std::fmt::Debug for Bus {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Bus")
            .field("port", &self.name)
            .field("config", &self.config)
            .field("stats", &self.stats)
            .finish()
    }
}

/// What a failed attempt means for the retry policy.
fn retryable(error: &Error, retry: &RetryPolicy) -> bool {
    match error {
        Error::NoStatus { .. } => retry.on_timeout,
        Error::Corrupt { .. } => retry.on_corrupt,
        Error::Status { error, .. } => retry.on_corrupt && error.kind == Some(StatusErrorKind::Crc),
        _ => false,
    }
}

/// A status whose length is not the one asked for was damaged on the way (a flipped LEN bit whose
/// shifted CRC matched by chance): corrupt, and so retried, rather than a servo's answer.
fn check_length(status: &Status, length: u16) -> Result<()> {
    if status.params.len() == usize::from(length) {
        return Ok(());
    }
    Err(Error::Corrupt {
        id: status.id,
        source: PacketError::Short {
            got: status.params.len(),
            wanted: usize::from(length),
        },
    })
}

fn io_error(during: &'static str, source: std::io::Error) -> Error {
    // EIO is what a pty or USB adapter gives once the other end has gone; serialport keeps only
    // its description, not the errno.
    if matches!(
        source.kind(),
        ErrorKind::BrokenPipe | ErrorKind::UnexpectedEof | ErrorKind::ConnectionReset
    ) || source.raw_os_error() == Some(5)
        || source.to_string() == "I/O error"
    {
        Error::Closed { during }
    } else {
        Error::Io { during, source }
    }
}

/// The kernel's latency timer file of a USB serial port (`/dev/ttyUSB0`, or a link to it such
/// as `/dev/serial/by-id/...`), when there is one.
fn latency_timer_file(port: &std::path::Path) -> Option<std::path::PathBuf> {
    let device = std::fs::canonicalize(port).ok()?;
    let file = std::path::Path::new("/sys/bus/usb-serial/devices")
        .join(device.file_name()?)
        .join("latency_timer");
    file.exists().then_some(file)
}

/// Refuses an adapter whose latency timer (milliseconds, in `file`) exceeds `allowed`.
///
/// An unreadable or unparsable file is not an error: the timer cannot be known, and the bus's
/// timeouts will say if it is too long.
pub fn check_latency_timer(file: &std::path::Path, allowed: Duration) -> Result<()> {
    let Some(ms) = std::fs::read_to_string(file)
        .ok()
        .and_then(|t| t.trim().parse::<u64>().ok())
    else {
        return Ok(());
    };
    if Duration::from_millis(ms) > allowed {
        return Err(Error::Config(format!(
            "the USB adapter's latency timer is {ms} ms ({}), above the {allowed:?} the bus \
             allows: set it to 1 ms (`echo 1 | sudo tee {}`) or raise BusConfig::latency",
            file.display(),
            file.display()
        )));
    }
    Ok(())
}

impl Bus {
    /// Opens a serial port (8N1, no flow control) at the configured baud rate.
    ///
    /// On Linux, a USB serial adapter whose latency timer (the kernel's `latency_timer` of the
    /// port, 16 ms by default for FTDI chips such as the U2D2's) exceeds
    /// [`BusConfig::latency`] is refused with an error saying how to lower it: status packets
    /// would wait in the adapter past every exchange's deadline.
    pub fn open(path: &str, config: BusConfig) -> Result<Bus> {
        if let Some(timer) = latency_timer_file(std::path::Path::new(path)) {
            check_latency_timer(&timer, config.latency)?;
        }
        let port = serialport::new(path, config.baud)
            .timeout(Duration::from_millis(10))
            .open()
            .map_err(|source| Error::Port {
                port: path.to_string(),
                source,
            })?;
        Bus::new(port, path, config)
    }

    /// A bus over an already open port (a pseudo-terminal to a simulated servo, for example).
    pub fn new(port: Box<dyn SerialPort>, name: &str, config: BusConfig) -> Result<Bus> {
        if config.baud == 0 {
            return Err(Error::Config("baud rate 0".into()));
        }
        if config.retry.attempts == 0 {
            return Err(Error::Config("retry policy with 0 attempts".into()));
        }
        Ok(Bus {
            port,
            name: name.to_string(),
            config,
            decoder: Decoder::new(),
            stats: BusStats::default(),
            torque_on: BTreeSet::new(),
            scratch: vec![0; 512],
        })
    }

    /// The settings.
    pub fn config(&self) -> &BusConfig {
        &self.config
    }

    /// Changes the settings (a new retry policy, say).
    pub fn set_config(&mut self, config: BusConfig) -> Result<()> {
        if config.baud == 0 || config.retry.attempts == 0 {
            return Err(Error::Config(
                "baud rate and retry attempts must be positive".into(),
            ));
        }
        self.config = config;
        Ok(())
    }

    /// What happened so far.
    pub fn stats(&self) -> BusStats {
        self.stats
    }

    /// How long to wait for `answers` status packets of `answer_bytes` each after sending
    /// `sent_bytes`: wire time of everything, a return delay per answer, latency both ways, margin.
    pub fn timeout_for(&self, sent_bytes: usize, answers: usize, answer_bytes: usize) -> Duration {
        let c = &self.config;
        wire_time(sent_bytes + answers * answer_bytes, c.baud)
            + c.return_delay * answers as u32
            + c.latency * 2
            + c.margin
    }

    fn send(&mut self, packet: &Packet) -> Result<usize> {
        let bytes = packet.encode()?;
        // Answers to an earlier, abandoned exchange must not be taken for this one's.
        // A failed flush is not fatal by itself: if the link is gone, the write says so.
        let _ = self.port.clear(ClearBuffer::Input);
        self.decoder.clear();
        self.port
            .write_all(&bytes)
            .map_err(|e| io_error("sending", e))?;
        self.port.flush().map_err(|e| io_error("sending", e))?;
        self.stats.sent += 1;
        Ok(bytes.len())
    }

    /// Reads until a status packet from `id` arrives or `deadline` passes.
    fn receive(&mut self, id: u8, deadline: Instant, timeout: Duration) -> Result<Status> {
        let mut last_corrupt: Option<PacketError> = None;
        loop {
            while let Some(item) = self.decoder.next_packet() {
                match item {
                    Ok(packet) if packet.id == id && packet.instruction == Instruction::Status => {
                        match Status::from_packet(&packet) {
                            Ok(status) => {
                                self.stats.received += 1;
                                return Ok(status);
                            }
                            Err(error) => {
                                self.stats.corrupt += 1;
                                last_corrupt = Some(error);
                            }
                        }
                    }
                    Ok(_) => self.stats.skipped += 1,
                    Err(error) => {
                        self.stats.corrupt += 1;
                        last_corrupt = Some(error);
                    }
                }
            }
            let now = Instant::now();
            if now >= deadline {
                return Err(match last_corrupt.or_else(|| self.decoder.incomplete()) {
                    Some(source) => Error::Corrupt { id, source },
                    None => {
                        self.stats.timeouts += 1;
                        Error::NoStatus { id, timeout }
                    }
                });
            }
            self.port
                .set_timeout(deadline - now)
                .map_err(|e| io_error("setting the read timeout", e.into()))?;
            match self.port.read(&mut self.scratch) {
                Ok(0) => return Err(Error::Closed { during: "reading" }),
                Ok(n) => self.decoder.push(&self.scratch[..n]),
                Err(e) if e.kind() == ErrorKind::TimedOut || e.kind() == ErrorKind::Interrupted => {
                }
                Err(e) => return Err(io_error("reading", e)),
            }
        }
    }

    /// Status errors and alerts of an answer, as errors.
    fn check(&mut self, status: &Status, alert_ok: bool) -> Result<()> {
        if status.error.kind.is_some() {
            return Err(Error::Status {
                id: status.id,
                error: status.error,
            });
        }
        if status.error.alert && !alert_ok {
            let hardware = self.hardware_error(status.id)?;
            return Err(Error::Hardware {
                id: status.id,
                status: hardware,
            });
        }
        Ok(())
    }

    /// Sends `request` to `id` and waits for its status, retrying as the policy says.
    fn exchange(
        &mut self,
        id: u8,
        request: &Request,
        answer_params: usize,
        alert_ok: bool,
    ) -> Result<Status> {
        let packet = request.to_packet(id)?;
        let mut attempt = 1;
        loop {
            let result = self.exchange_once(id, &packet, answer_params, alert_ok);
            match result {
                Err(ref e)
                    if attempt < self.config.retry.attempts && retryable(e, &self.config.retry) =>
                {
                    attempt += 1;
                    self.stats.retries += 1;
                }
                other => return other,
            }
        }
    }

    fn exchange_once(
        &mut self,
        id: u8,
        packet: &Packet,
        answer_params: usize,
        alert_ok: bool,
    ) -> Result<Status> {
        let sent = self.send(packet)?;
        let timeout = self.timeout_for(sent, 1, OVERHEAD + 2 + answer_params + answer_params / 3);
        let status = self.receive(id, Instant::now() + timeout, timeout)?;
        self.check(&status, alert_ok)?;
        Ok(status)
    }

    /// Pings a servo: its model number and firmware.
    pub fn ping(&mut self, id: u8) -> Result<PingInfo> {
        let status = self.exchange(id, &Request::Ping, 3, true)?;
        status
            .ping_info()
            .map_err(|source| Error::Corrupt { id, source })
    }

    /// Reads `length` bytes of the control table of `id` from `address`.
    pub fn read(&mut self, id: u8, address: u16, length: u16) -> Result<Vec<u8>> {
        let request = Request::Read { address, length };
        let status = self.exchange(
            id,
            &request,
            usize::from(length),
            address == ct::HARDWARE_ERROR_STATUS,
        )?;
        check_length(&status, length)?;
        Ok(status.params)
    }

    /// Reads a 1-byte item.
    pub fn read_u8(&mut self, id: u8, address: u16) -> Result<u8> {
        Ok(self.read(id, address, 1)?[0])
    }

    /// Reads a 4-byte signed item (positions, velocities).
    pub fn read_i32(&mut self, id: u8, address: u16) -> Result<i32> {
        let b = self.read(id, address, 4)?;
        Ok(i32::from_le_bytes([b[0], b[1], b[2], b[3]]))
    }

    /// Writes `data` into the control table of `id` at `address` and waits for the status.
    pub fn write(&mut self, id: u8, address: u16, data: &[u8]) -> Result<()> {
        self.write_with(id, address, data, false)
    }

    fn write_with(&mut self, id: u8, address: u16, data: &[u8], alert_ok: bool) -> Result<()> {
        let request = Request::Write {
            address,
            data: data.to_vec(),
        };
        self.exchange(id, &request, 0, alert_ok).map(|_| ())
    }

    /// Registers a write, applied by [`Bus::action`].
    pub fn reg_write(&mut self, id: u8, address: u16, data: &[u8]) -> Result<()> {
        let request = Request::RegWrite {
            address,
            data: data.to_vec(),
        };
        self.exchange(id, &request, 0, false).map(|_| ())
    }

    /// Applies a registered write.
    ///
    /// Not retried blindly: a second Action with nothing registered is refused (Instruction
    /// error), so an Action whose status was lost would be reported failed although it was
    /// applied. After a lost or damaged status the servo's Registered Instruction flag says
    /// whether the write is still pending, and only then is the Action sent again.
    pub fn action(&mut self, id: u8) -> Result<()> {
        use crate::device::control_table::REGISTERED_INSTRUCTION;
        let packet = Request::Action.to_packet(id)?;
        let mut attempt = 1;
        loop {
            match self.exchange_once(id, &packet, 0, false) {
                Err(e)
                    if attempt < self.config.retry.attempts
                        && retryable(&e, &self.config.retry) =>
                {
                    attempt += 1;
                    self.stats.retries += 1;
                    let pending = self.read(id, REGISTERED_INSTRUCTION, 1)?;
                    if pending.first() == Some(&0) {
                        return Ok(());
                    }
                }
                other => return other.map(|_| ()),
            }
        }
    }

    /// Restarts a servo (which clears its hardware error).
    pub fn reboot(&mut self, id: u8) -> Result<()> {
        self.exchange(id, &Request::Reboot, 0, true)?;
        self.torque_on.remove(&id);
        Ok(())
    }

    /// Restores a servo's factory settings.
    pub fn factory_reset(&mut self, id: u8, mode: FactoryResetMode) -> Result<()> {
        self.exchange(id, &Request::FactoryReset(mode), 0, true)?;
        self.torque_on.remove(&id);
        Ok(())
    }

    /// The Hardware Error Status (address 70) of a servo.
    pub fn hardware_error(&mut self, id: u8) -> Result<HardwareError> {
        Ok(HardwareError(self.read_u8(id, ct::HARDWARE_ERROR_STATUS)?))
    }

    /// Turns a servo's torque on or off. Turning it off succeeds even when the servo is in alert.
    ///
    /// A servo is counted as on (to be turned off on drop) from the moment the bus asks for it:
    /// a servo that applied the write but whose status was lost is energised all the same.
    pub fn set_torque(&mut self, id: u8, on: bool) -> Result<()> {
        if on {
            self.torque_on.insert(id);
        }
        self.write_with(id, ct::TORQUE_ENABLE, &[u8::from(on)], !on)?;
        if !on {
            self.torque_on.remove(&id);
        }
        Ok(())
    }

    /// Writes the same item of several servos in one packet; servos do not answer a sync write.
    pub fn sync_write(&mut self, address: u16, entries: &[(u8, &[u8])]) -> Result<()> {
        let length = entries.first().map_or(0, |(_, d)| d.len());
        let length = u16::try_from(length).map_err(|_| PacketError::TooLong(length))?;
        let request = Request::SyncWrite {
            address,
            length,
            entries: entries.iter().map(|(id, d)| (*id, d.to_vec())).collect(),
        };
        let packet = request.to_packet(0)?;
        self.send(&packet)?;
        // Wait out the wire time so that the next instruction does not talk over this one.
        let bytes = packet.encode()?.len();
        std::thread::sleep(wire_time(bytes, self.config.baud));
        Ok(())
    }

    /// Reads the same item from several servos; the answers come back in the order of `ids`.
    ///
    /// One missing or corrupt answer fails the attempt, and the whole sync read is retried.
    pub fn sync_read(&mut self, address: u16, length: u16, ids: &[u8]) -> Result<Vec<Vec<u8>>> {
        let request = Request::SyncRead {
            address,
            length,
            ids: ids.to_vec(),
        };
        let packet = request.to_packet(0)?;
        let mut attempt = 1;
        loop {
            match self.sync_read_once(&packet, length, ids) {
                Err(ref e)
                    if attempt < self.config.retry.attempts && retryable(e, &self.config.retry) =>
                {
                    attempt += 1;
                    self.stats.retries += 1;
                }
                other => return other,
            }
        }
    }

    fn sync_read_once(&mut self, packet: &Packet, length: u16, ids: &[u8]) -> Result<Vec<Vec<u8>>> {
        let sent = self.send(packet)?;
        let answer = OVERHEAD + 2 + usize::from(length) + usize::from(length) / 3;
        let timeout = self.timeout_for(sent, ids.len(), answer);
        let deadline = Instant::now() + timeout;
        let mut out = Vec::with_capacity(ids.len());
        for &id in ids {
            let status = self.receive(id, deadline, timeout)?;
            self.check(&status, false)?;
            check_length(&status, length)?;
            out.push(status.params);
        }
        Ok(out)
    }

    /// Both axes' (or any servos') goal positions in ticks, in one sync write.
    pub fn set_goal_positions(&mut self, goals: &[(u8, i32)]) -> Result<()> {
        let data: Vec<(u8, [u8; 4])> = goals.iter().map(|(id, t)| (*id, t.to_le_bytes())).collect();
        let entries: Vec<(u8, &[u8])> = data.iter().map(|(id, b)| (*id, &b[..])).collect();
        self.sync_write(ct::GOAL_POSITION, &entries)
    }

    /// Present positions in ticks, by one sync read, in the order of `ids`.
    pub fn present_positions(&mut self, ids: &[u8]) -> Result<Vec<i32>> {
        Ok(self
            .sync_read(ct::PRESENT_POSITION, 4, ids)?
            .into_iter()
            .map(|b| i32::from_le_bytes([b[0], b[1], b[2], b[3]]))
            .collect())
    }

    /// Turns torque off on every servo this bus turned it on; returns the first failure.
    pub fn torque_off_all(&mut self) -> Result<()> {
        let ids: Vec<u8> = self.torque_on.iter().copied().collect();
        let mut first = Ok(());
        for id in ids {
            if let Err(e) = self.set_torque(id, false) {
                if first.is_ok() {
                    first = Err(e);
                }
                // The bus will not try again on drop: a servo that cannot be reached cannot be
                // told, and only its own Bus Watchdog (address 98, when armed) would stop it.
                self.torque_on.remove(&id);
            }
        }
        first
    }
}

impl Drop for Bus {
    fn drop(&mut self) {
        // A tilted board left powered would keep pushing the marble; errors have nowhere to go here.
        let _ = self.torque_off_all();
    }
}
