//! Finding, starting and reaching the Rerun viewer (the `rerun` executable, installed
//! separately: `pip install 'rerun-sdk==0.36.3'`).

use std::net::{TcpStream, ToSocketAddrs};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::Duration;

use crate::ViewerError;

/// Name of the viewer executable.
pub const VIEWER_EXECUTABLE: &str = "rerun";
/// Default port of a Rerun viewer's gRPC server.
pub const DEFAULT_VIEWER_PORT: u16 = 9876;
/// How long a viewer address is probed before it counts as unreachable.
pub const PROBE_TIMEOUT: Duration = Duration::from_secs(1);

/// Version of the Rerun SDK this crate logs with (`0.36.3`).
pub fn sdk_version() -> String {
    rerun::build_info().version.to_string()
}

/// How to install a viewer matching the SDK.
pub fn install_hint() -> String {
    let v = sdk_version();
    format!(
        "Install the viewer of the same version with `pip install 'rerun-sdk=={v}'` \
         (then `rerun analytics disable`), or `cargo binstall rerun-cli@{v}`"
    )
}

/// Find an executable: a path with a directory part is taken as it is (if it exists),
/// a bare name is searched on `PATH`.
pub fn find_executable(name: &Path) -> Option<PathBuf> {
    if name.components().count() > 1 {
        return name.is_file().then(|| name.to_path_buf());
    }
    let path = std::env::var_os("PATH")?;
    std::env::split_paths(&path)
        .map(|dir| dir.join(name))
        .find(|p| p.is_file())
}

/// The executable to use, or a [`ViewerError::ViewerNotFound`] with install hints.
pub fn require_executable(executable: Option<&Path>) -> Result<PathBuf, ViewerError> {
    let name = executable.unwrap_or(Path::new(VIEWER_EXECUTABLE));
    find_executable(name).ok_or_else(|| ViewerError::ViewerNotFound {
        executable: name.display().to_string(),
        where_: if name.components().count() > 1 {
            String::new()
        } else {
            " on PATH".into()
        },
        hint: install_hint(),
    })
}

/// `major.minor.patch` in the output of `rerun --version` (e.g. `rerun-cli 0.36.3 [rustc …]`).
pub fn parse_version(output: &str) -> Option<(u64, u64, u64)> {
    output.split_whitespace().find_map(|word| {
        let mut it = word.split(['.', '-', '+']);
        let major = it.next()?.parse().ok()?;
        let minor = it.next()?.parse().ok()?;
        let patch = it.next()?.parse().ok()?;
        Some((major, minor, patch))
    })
}

/// How long [`version_warning`] waits for `rerun --version`.
pub const VERSION_TIMEOUT: std::time::Duration = std::time::Duration::from_secs(5);

/// A warning if the viewer's version differs from the SDK's in major or minor (Rerun
/// makes no compatibility promise across minor versions), or if it does not answer
/// within [`VERSION_TIMEOUT`]; None if it matches or the version cannot be read.
pub fn version_warning(executable: &Path) -> Option<String> {
    let mut child = Command::new(executable)
        .arg("--version")
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .ok()?;
    // A viewer that does not answer `--version` (a broken install, a script waiting on
    // something) is not waited for: the check is skipped, with a warning.
    let started = std::time::Instant::now();
    loop {
        match child.try_wait() {
            Ok(Some(_)) => break,
            Ok(None) if started.elapsed() < VERSION_TIMEOUT => {
                std::thread::sleep(std::time::Duration::from_millis(10));
            }
            _ => {
                let _ = child.kill();
                let _ = child.wait();
                return Some(format!(
                    "`{} --version` did not answer within {} s: the viewer's version is not \
                     checked. {}",
                    executable.display(),
                    VERSION_TIMEOUT.as_secs(),
                    install_hint()
                ));
            }
        }
    }
    let mut stdout = String::new();
    if let Some(mut o) = child.stdout.take() {
        use std::io::Read as _;
        let _ = o.read_to_string(&mut stdout);
    }
    let text = stdout;
    let viewer = parse_version(&text)?;
    let sdk = parse_version(&sdk_version())?;
    (viewer.0 != sdk.0 || viewer.1 != sdk.1).then(|| {
        format!(
            "the Rerun viewer {} is version {}.{}.{}, the recording is written by SDK {}; \
             files may not load. {}",
            executable.display(),
            viewer.0,
            viewer.1,
            viewer.2,
            sdk_version(),
            install_hint()
        )
    })
}

/// A viewer address: the gRPC URL to stream to and the `host:port` to probe.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ViewerAddress {
    /// `rerun+http://host:port/proxy`.
    pub url: String,
    /// `host:port`.
    pub host_port: String,
}

/// Parse `--connect ADDR`: `host:port`, `:port`, `host` (port 9876), or a full
/// `rerun+http(s)://host:port/proxy` URL.
pub fn parse_address(value: &str) -> Result<ViewerAddress, ViewerError> {
    let bad = |reason: &str| ViewerError::InvalidAddress {
        value: value.to_string(),
        reason: reason.to_string(),
    };
    let v = value.trim();
    if v.is_empty() {
        return Err(bad("empty address"));
    }
    let (scheme, rest) = match v.split_once("://") {
        Some((s, rest)) => match s {
            "rerun+http" | "rerun" => ("rerun+http", rest),
            "rerun+https" | "rerun+tls" => ("rerun+https", rest),
            _ => {
                return Err(bad(
                    "expected host:port or a rerun+http://host:port/proxy URL",
                ));
            }
        },
        None => ("rerun+http", v),
    };
    let (authority, path) = match rest.split_once('/') {
        Some((a, p)) => (a, p),
        None => (rest, "proxy"),
    };
    if !path.is_empty() && path != "proxy" {
        return Err(bad(
            "the URL path must be /proxy (the viewer's message proxy)",
        ));
    }
    let (host, port) = match authority.rsplit_once(':') {
        Some((h, p)) if !p.contains(']') => {
            let port: u16 = p
                .parse()
                .map_err(|_| bad("the port must be a number 1–65535"))?;
            if port == 0 {
                return Err(bad("the port must be a number 1–65535"));
            }
            (if h.is_empty() { "127.0.0.1" } else { h }, port)
        }
        _ => (authority, DEFAULT_VIEWER_PORT),
    };
    if host.is_empty() {
        return Err(bad("missing host"));
    }
    if host.chars().any(|c| c.is_whitespace() || c == '/') {
        return Err(bad("invalid host"));
    }
    let host_port = format!("{host}:{port}");
    Ok(ViewerAddress {
        url: format!("{scheme}://{host_port}/proxy"),
        host_port,
    })
}

/// Whether something accepts TCP connections at `host:port` within [`PROBE_TIMEOUT`].
pub fn probe(host_port: &str) -> bool {
    let Ok(addrs) = host_port.to_socket_addrs() else {
        return false;
    };
    addrs
        .into_iter()
        .any(|a| TcpStream::connect_timeout(&a, PROBE_TIMEOUT).is_ok())
}

/// What answers at a viewer address ([`probe_viewer`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Probe {
    /// Nothing accepts TCP connections there.
    Nothing,
    /// Something accepts connections but does not answer as an HTTP/2 (gRPC) server:
    /// streaming to it would wait forever.
    NotAViewer,
    /// An HTTP/2 server answered (a Rerun viewer's gRPC endpoint).
    Viewer,
}

/// Whether a Rerun viewer answers at `host:port`: a TCP connection within
/// [`PROBE_TIMEOUT`], then the HTTP/2 client preface and an empty SETTINGS frame (RFC
/// 9113 §3.4), to which an HTTP/2 server answers with its own SETTINGS frame (type 4)
/// within [`PROBE_TIMEOUT`]. A listener that accepts and stays silent is not a viewer.
pub fn probe_viewer(host_port: &str) -> Probe {
    use std::io::{Read as _, Write as _};
    let Ok(addrs) = host_port.to_socket_addrs() else {
        return Probe::Nothing;
    };
    let mut found = Probe::Nothing;
    for a in addrs {
        let Ok(mut s) = TcpStream::connect_timeout(&a, PROBE_TIMEOUT) else {
            continue;
        };
        found = Probe::NotAViewer;
        let _ = s.set_read_timeout(Some(PROBE_TIMEOUT));
        let _ = s.set_write_timeout(Some(PROBE_TIMEOUT));
        const PREFACE: &[u8] = b"PRI * HTTP/2.0\r\n\r\nSM\r\n\r\n";
        // An empty SETTINGS frame: length 0, type 4, flags 0, stream 0.
        const SETTINGS: [u8; 9] = [0, 0, 0, 4, 0, 0, 0, 0, 0];
        if s.write_all(PREFACE)
            .and_then(|()| s.write_all(&SETTINGS))
            .is_err()
        {
            continue;
        }
        let mut head = [0u8; 9];
        if s.read_exact(&mut head).is_ok() && head[3] == 4 {
            return Probe::Viewer;
        }
    }
    found
}

/// Start a viewer (detached) through the SDK, waiting until its port is bound; returns
/// its address. Reuses a viewer already listening on the default port.
pub fn spawn_viewer(executable: &Path) -> Result<ViewerAddress, ViewerError> {
    let opts = rerun::SpawnOptions {
        executable_path: Some(executable.display().to_string()),
        wait_for_bind: true,
        hide_welcome_screen: true,
        ..Default::default()
    };
    let info = rerun::spawn(&opts).map_err(|e| ViewerError::ViewerLaunch {
        executable: executable.to_path_buf(),
        reason: e.to_string(),
    })?;
    let addr = parse_address(&format!("127.0.0.1:{}", info.port))?;
    if probe_viewer(&addr.host_port) != Probe::Viewer {
        return Err(ViewerError::ViewerLaunch {
            executable: executable.to_path_buf(),
            reason: format!(
                "the viewer did not open {} (no display? try `excite view FILE.rrd` later)",
                addr.host_port
            ),
        });
    }
    Ok(addr)
}

/// What [`open_recording`] did.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Launched {
    /// The viewer executable.
    pub executable: PathBuf,
    /// Process id of the viewer.
    pub pid: u32,
    /// A version warning, if any.
    pub warning: Option<String>,
}

/// How long [`open_recording`] watches a new viewer for an immediate failure.
pub const VIEWER_STARTUP: std::time::Duration = std::time::Duration::from_secs(1);

/// Open a saved recording in a new viewer process (`rerun FILE.rrd`), detached from this
/// process. The file must exist and start like an `.rrd` file; a viewer that exits with
/// a failure within [`VIEWER_STARTUP`] is an error.
pub fn open_recording(file: &Path, executable: Option<&Path>) -> Result<Launched, ViewerError> {
    check_rrd_magic(file)?;
    let exe = require_executable(executable)?;
    let warning = version_warning(&exe);
    let mut child = Command::new(&exe)
        .arg(file)
        .stdin(Stdio::null())
        .spawn()
        .map_err(|e| ViewerError::ViewerLaunch {
            executable: exe.clone(),
            reason: e.to_string(),
        })?;
    // A viewer that cannot open the file (an unsupported version, a broken install)
    // exits at once with its own message on stderr: that is a failure, not "opened".
    let started = std::time::Instant::now();
    while started.elapsed() < VIEWER_STARTUP {
        match child.try_wait() {
            Ok(Some(status)) if !status.success() => {
                return Err(ViewerError::ViewerLaunch {
                    executable: exe,
                    reason: format!(
                        "it exited at start ({status}); its own message, if any, is above"
                    ),
                });
            }
            Ok(Some(_)) => break,
            Ok(None) => std::thread::sleep(std::time::Duration::from_millis(20)),
            Err(_) => break,
        }
    }
    Ok(Launched {
        executable: exe,
        pid: child.id(),
        warning,
    })
}

/// Check that `file` exists and begins with an RRD magic number.
pub fn check_rrd_magic(file: &Path) -> Result<(), ViewerError> {
    use std::io::Read as _;
    let bad = |reason: String| ViewerError::ReadFile {
        path: file.to_path_buf(),
        reason,
    };
    let mut f = std::fs::File::open(file).map_err(|e| bad(e.to_string()))?;
    let mut magic = [0u8; 4];
    f.read_exact(&mut magic)
        .map_err(|_| bad("too short to be an .rrd file".into()))?;
    let known = std::iter::once(&rerun::external::re_log_encoding::RRD_FOURCC)
        .chain(rerun::external::re_log_encoding::OLD_RRD_FOURCC);
    if known.into_iter().any(|m| *m == magic) {
        Ok(())
    } else {
        Err(bad(format!(
            "not an .rrd file (starts with {:?}, expected {:?})",
            String::from_utf8_lossy(&magic),
            String::from_utf8_lossy(&rerun::external::re_log_encoding::RRD_FOURCC)
        )))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn addresses() {
        let a = parse_address("127.0.0.1:9877").unwrap();
        assert_eq!(a.url, "rerun+http://127.0.0.1:9877/proxy");
        assert_eq!(a.host_port, "127.0.0.1:9877");
        assert_eq!(
            parse_address("localhost").unwrap().url,
            "rerun+http://localhost:9876/proxy"
        );
        assert_eq!(
            parse_address(":9000").unwrap().url,
            "rerun+http://127.0.0.1:9000/proxy"
        );
        assert_eq!(
            parse_address("rerun+http://10.0.0.2:9876/proxy")
                .unwrap()
                .host_port,
            "10.0.0.2:9876"
        );
        for bad in [
            "",
            "host:0",
            "host:99999",
            "http://x:1/proxy",
            "rerun+http://x:1/other",
        ] {
            let e = parse_address(bad).unwrap_err().to_string();
            assert!(e.starts_with(&format!("viewer address {bad:?}")), "{e}");
        }
    }

    #[test]
    fn versions() {
        assert_eq!(
            parse_version("rerun-cli 0.36.3 [rustc 1.95.0]"),
            Some((0, 36, 3))
        );
        assert_eq!(parse_version("rerun 0.36.0-rc.1"), Some((0, 36, 0)));
        assert_eq!(parse_version("nothing here"), None);
        assert_eq!(parse_version(&sdk_version()), Some((0, 36, 3)));
    }
}
