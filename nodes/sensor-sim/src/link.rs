//! The simulated unit's side of the link: a pseudo-terminal (behind a stable symlink, like
//! /dev/rfcomm0) or a TCP listener. The link counts as connected once the host has sent a byte
//! (the bridge always starts with a command), as an HC-05 only carries data to a paired host.
use std::io::{Read, Write};
use std::net::{TcpListener, TcpStream};
use std::os::fd::{AsRawFd, OwnedFd};
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc;

use anyhow::Context;
use nix::fcntl::{FcntlArg, OFlag, fcntl};
use nix::sys::termios;

pub enum Endpoint {
    Pty(PathBuf),
    Tcp(String),
}

enum Open {
    Pty {
        master: std::fs::File,
        _slave: OwnedFd,
    },
    Tcp {
        listener: TcpListener,
        stream: Option<TcpStream>,
    },
}

/// One side of the link, with commands from the host arriving on a channel.
pub struct Link {
    endpoint: Endpoint,
    open: Option<Open>,
    commands: Option<mpsc::Receiver<u8>>,
    reader_stop: Arc<AtomicBool>,
    connected: bool,
}

fn set_nonblocking(fd: &impl AsRawFd) -> anyhow::Result<()> {
    // SAFETY: the descriptor is owned by the caller and stays open for the call.
    let fd = unsafe { std::os::fd::BorrowedFd::borrow_raw(fd.as_raw_fd()) };
    let flags = OFlag::from_bits_truncate(fcntl(fd, FcntlArg::F_GETFL)?);
    fcntl(fd, FcntlArg::F_SETFL(flags | OFlag::O_NONBLOCK))?;
    Ok(())
}

/// Reads commands until `stop` is set; then it drops its descriptor, so that closing the link
/// really closes it (a reader blocked on a duplicate would keep a pty alive).
fn spawn_command_reader(
    mut reader: impl Read + Send + 'static,
    stop: Arc<AtomicBool>,
) -> mpsc::Receiver<u8> {
    let (tx, rx) = mpsc::channel();
    std::thread::spawn(move || {
        let mut buf = [0u8; 64];
        while !stop.load(Ordering::Relaxed) {
            match reader.read(&mut buf) {
                Ok(0) => return,
                Ok(n) => {
                    for &b in &buf[..n] {
                        if tx.send(b).is_err() {
                            return;
                        }
                    }
                }
                Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
                Err(e) if e.kind() == std::io::ErrorKind::WouldBlock => {
                    std::thread::sleep(std::time::Duration::from_millis(5))
                }
                Err(_) => return,
            }
        }
    });
    rx
}

impl Link {
    pub fn new(endpoint: Endpoint) -> Self {
        Link {
            endpoint,
            open: None,
            commands: None,
            reader_stop: Arc::new(AtomicBool::new(false)),
            connected: false,
        }
    }

    pub fn describe(&self) -> String {
        match &self.endpoint {
            Endpoint::Pty(p) => p.display().to_string(),
            Endpoint::Tcp(a) => format!("tcp://{a}"),
        }
    }

    /// Creates the pseudo-terminal (and its symlink) or the listener.
    pub fn up(&mut self) -> anyhow::Result<()> {
        self.connected = false;
        match &self.endpoint {
            Endpoint::Pty(link) => {
                let pty = nix::pty::openpty(None, None).context("openpty")?;
                // Raw mode: the line discipline must pass every byte unchanged.
                let mut attrs = termios::tcgetattr(&pty.slave)?;
                termios::cfmakeraw(&mut attrs);
                termios::tcsetattr(&pty.slave, termios::SetArg::TCSANOW, &attrs)?;
                let name = nix::unistd::ttyname(&pty.slave).context("ttyname")?;
                replace_symlink(&name, link)?;
                let master = std::fs::File::from(pty.master);
                let reader = master.try_clone()?;
                // Shared by the duplicate: the reader polls, and can be told to stop.
                set_nonblocking(&master)?;
                self.reader_stop = Arc::new(AtomicBool::new(false));
                self.commands = Some(spawn_command_reader(reader, self.reader_stop.clone()));
                self.open = Some(Open::Pty {
                    master,
                    _slave: pty.slave,
                });
            }
            Endpoint::Tcp(addr) => {
                let listener = match self.open.take() {
                    Some(Open::Tcp { listener, .. }) => listener,
                    _ => TcpListener::bind(addr).with_context(|| format!("listening on {addr}"))?,
                };
                listener.set_nonblocking(true)?;
                self.open = Some(Open::Tcp {
                    listener,
                    stream: None,
                });
            }
        }
        Ok(())
    }

    /// Takes the link away (the device disappears / Bluetooth drops).
    pub fn down(&mut self) {
        self.connected = false;
        self.commands = None;
        self.reader_stop.store(true, Ordering::Relaxed);
        match self.open.take() {
            Some(Open::Pty { .. }) => {
                if let Endpoint::Pty(link) = &self.endpoint {
                    let _ = std::fs::remove_file(link);
                }
            }
            Some(Open::Tcp { listener, .. }) => {
                // Keep listening; only the connection drops.
                self.open = Some(Open::Tcp {
                    listener,
                    stream: None,
                });
            }
            None => {}
        }
    }

    pub fn is_up(&self) -> bool {
        self.open.is_some()
    }

    /// Whether the host is there to receive (it has sent at least one byte on this link).
    pub fn connected(&self) -> bool {
        self.connected
    }

    /// Commands received since the last call (accepting a TCP client first).
    pub fn poll_commands(&mut self) -> Vec<u8> {
        if let Some(Open::Tcp { listener, stream }) = &mut self.open
            && stream.is_none()
            && let Ok((s, _)) = listener.accept()
        {
            let _ = s.set_nodelay(true);
            let _ = s.set_nonblocking(true);
            if let Ok(reader) = s.try_clone() {
                self.reader_stop = Arc::new(AtomicBool::new(false));
                self.commands = Some(spawn_command_reader(reader, self.reader_stop.clone()));
            }
            *stream = Some(s);
        }
        let bytes: Vec<u8> = self
            .commands
            .as_ref()
            .map(|rx| rx.try_iter().collect())
            .unwrap_or_default();
        if !bytes.is_empty() {
            self.connected = true;
        }
        bytes
    }

    /// Writes what the link takes now; returns how many bytes went out (the rest is lost, as
    /// on a radio link whose buffer is full).
    pub fn write(&mut self, bytes: &[u8]) -> usize {
        if !self.connected {
            return 0;
        }
        let result = match &mut self.open {
            Some(Open::Pty { master, .. }) => master.write(bytes),
            Some(Open::Tcp {
                stream: Some(s), ..
            }) => s.write(bytes),
            _ => return 0,
        };
        match result {
            Ok(n) => n,
            Err(e) if e.kind() == std::io::ErrorKind::WouldBlock => 0,
            Err(_) => {
                // The host went away.
                if let Some(Open::Tcp { stream, .. }) = &mut self.open {
                    *stream = None;
                    self.reader_stop.store(true, Ordering::Relaxed);
                }
                self.connected = false;
                0
            }
        }
    }
}

fn replace_symlink(target: &Path, link: &Path) -> anyhow::Result<()> {
    if let Some(dir) = link.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir)?;
    }
    let tmp = link.with_extension("new-link");
    let _ = std::fs::remove_file(&tmp);
    std::os::unix::fs::symlink(target, &tmp)?;
    std::fs::rename(&tmp, link).with_context(|| format!("creating {}", link.display()))?;
    Ok(())
}

impl Drop for Link {
    fn drop(&mut self) {
        self.down();
    }
}
