//! Output files written whole or not at all.
use std::io::Write;
use std::path::{Path, PathBuf};

use anyhow::Context;

/// Writes `bytes` to `path` through [`write_atomically_with`].
pub fn write_atomically(path: &Path, bytes: &[u8]) -> anyhow::Result<()> {
    write_atomically_with(path, |w| Ok(w.write_all(bytes)?))
}

/// Writes `path` through `write` (buffered) into a temporary file beside it, renamed into place
/// only when everything was written: a failure leaves no half-written file, and no temporary one.
pub fn write_atomically_with(
    path: &Path,
    write: impl FnOnce(&mut dyn Write) -> anyhow::Result<()>,
) -> anyhow::Result<()> {
    let dir = path
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    let (tmp, file) = tempfile_in(dir)?;
    let written = (|| {
        let mut out = std::io::BufWriter::new(file);
        write(&mut out)?;
        out.into_inner().map_err(|e| e.into_error())?.sync_all()?;
        std::fs::rename(&tmp, path)?;
        anyhow::Ok(())
    })()
    .with_context(|| format!("cannot write {}", path.display()));
    if written.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    written
}

/// Whether `path` is `-`: standard input (an input) or standard output (an output).
pub fn is_stdio(path: &Path) -> bool {
    path.as_os_str() == "-"
}

/// Writes an output: to standard output for `-` (a pipe), else through
/// [`write_atomically_with`].
pub fn write_output(
    path: &Path,
    write: impl FnOnce(&mut dyn Write) -> anyhow::Result<()>,
) -> anyhow::Result<()> {
    if is_stdio(path) {
        let mut out = Stdout {
            out: std::io::BufWriter::new(std::io::stdout().lock()),
            closed: false,
        };
        let written = write(&mut out).and_then(|()| Ok(out.flush()?));
        return match written {
            Err(_) if out.closed => Err(StdoutClosed.into()),
            Err(e) => Err(e.context("cannot write to standard output")),
            Ok(()) => Ok(()),
        };
    }
    write_atomically_with(path, write)
}

/// Standard output went away: the reader of the pipe quit (`| head` does once it has its
/// lines). Nothing was lost that anyone reads; the command ends quietly with success, as
/// ripgrep does, instead of `print!`'s panic.
#[derive(Debug, thiserror::Error)]
#[error("standard output was closed by its reader")]
pub struct StdoutClosed;

/// Whether `e` is (or was caused by) [`StdoutClosed`].
pub fn is_stdout_closed(e: &anyhow::Error) -> bool {
    e.chain().any(|c| c.is::<StdoutClosed>())
}

/// Writes `text` to standard output; a closed pipe is [`StdoutClosed`], not a panic.
pub fn print(text: &str) -> anyhow::Result<()> {
    let mut out = Stdout {
        out: std::io::stdout().lock(),
        closed: false,
    };
    match out.write_all(text.as_bytes()).and_then(|()| out.flush()) {
        Err(_) if out.closed => Err(StdoutClosed.into()),
        Err(e) => Err(anyhow::Error::new(e).context("cannot write to standard output")),
        Ok(()) => Ok(()),
    }
}

/// Standard output that remembers a closed pipe, whatever error type the writer above it
/// (JSON, CSV) turns the broken pipe into.
struct Stdout<W> {
    out: W,
    closed: bool,
}

impl<W: Write> Stdout<W> {
    fn watch<T>(&mut self, r: std::io::Result<T>) -> std::io::Result<T> {
        if r.as_ref()
            .is_err_and(|e| e.kind() == std::io::ErrorKind::BrokenPipe)
        {
            self.closed = true;
        }
        r
    }
}

impl<W: Write> Write for Stdout<W> {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        let r = self.out.write(buf);
        self.watch(r)
    }
    fn flush(&mut self) -> std::io::Result<()> {
        let r = self.out.flush();
        self.watch(r)
    }
}

/// Refuses an output that is one of the command's inputs (the same file under any name or link),
/// so no command can replace what it reads.
pub fn refuse_overwriting_inputs(output: &Path, inputs: &[&Path]) -> anyhow::Result<()> {
    if is_stdio(output) {
        return Ok(());
    }
    for input in inputs {
        if same_file::is_same_file(output, input).unwrap_or(false) {
            anyhow::bail!(
                "{} is an input of this command; choose another output (nothing was written)",
                output.display()
            );
        }
    }
    Ok(())
}

/// A path for a temporary file beside `path`, unique to this process and call, hidden (a
/// leading dot) and never the name of a finished output.
pub fn temporary_path_beside(path: &Path) -> PathBuf {
    static NEXT: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);
    let n = NEXT.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    let dir = path
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    dir.join(format!(".gait-{}-{n}.tmp", std::process::id()))
}

fn tempfile_in(dir: &Path) -> anyhow::Result<(PathBuf, std::fs::File)> {
    // Unique within the process too: files may be written from several threads at once.
    let path = temporary_path_beside(&dir.join("output"));
    let file = std::fs::File::create(&path)
        .with_context(|| format!("cannot create a file in {}", dir.display()))?;
    Ok((path, file))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A write that fails half-way leaves neither the file nor a temporary one, and an existing
    /// file as it was.
    #[test]
    fn a_failed_write_leaves_no_half_written_file() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("a.json");
        let failed = write_atomically_with(&path, |w| {
            w.write_all(b"{\"half\": ")?;
            anyhow::bail!("the analysis failed")
        });
        let message = format!("{:#}", failed.unwrap_err());
        assert!(message.contains("cannot write") && message.contains("the analysis failed"));
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 0);
        write_atomically(&path, b"{}").unwrap();
        assert!(write_atomically_with(&path, |_| anyhow::bail!("no")).is_err());
        assert_eq!(std::fs::read(&path).unwrap(), b"{}");
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1);
    }

    /// An output that is an input, by its own name, another spelling or a hard link, is refused;
    /// a new file or another file is not.
    #[test]
    fn an_input_is_never_an_output() {
        let dir = tempfile::tempdir().unwrap();
        let input = dir.path().join("rec.mcap");
        std::fs::write(&input, b"recording").unwrap();
        let link = dir.path().join("link.mcap");
        std::fs::hard_link(&input, &link).unwrap();
        let spelt = dir.path().join(".").join("rec.mcap");
        for output in [&input, &link, &spelt] {
            let err = refuse_overwriting_inputs(output, &[&input]).unwrap_err();
            assert!(err.to_string().contains("is an input"), "{err}");
        }
        let other = dir.path().join("other.mcap");
        refuse_overwriting_inputs(&other, &[&input]).unwrap();
        std::fs::write(&other, b"x").unwrap();
        refuse_overwriting_inputs(&other, &[&input]).unwrap();
    }
}
