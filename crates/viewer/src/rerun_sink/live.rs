//! The live viewer of a [`RerunSink`](super::RerunSink): starting one (`--spawn`) or
//! reaching one that is already running (`--connect`), the notices when neither works
//! (the file is still written), and the SDK's gRPC sink that streams to it.

use rerun::external::re_uri;
use rerun::sink::GrpcSink;

use super::options::{LiveViewer, RerunSinkOptions};
use crate::ViewerError;
use crate::launch;
use crate::sink::{LiveStatus, Notice};

/// Set up the live viewer `opts` asks for: the URL to stream to, if any, and the
/// live-viewer state. A viewer that cannot be started or reached is reported in
/// `notices` (with where the recording still goes), not as an error; an address that
/// does not parse is an error.
pub(super) fn start(
    opts: &RerunSinkOptions,
    notices: &mut Vec<Notice>,
) -> Result<(Option<String>, LiveStatus), ViewerError> {
    let (live_url, live) = match &opts.live {
        LiveViewer::None => (None, LiveStatus::NotRequested),
        LiveViewer::Spawn => {
            match launch::require_executable(opts.viewer_executable.as_deref()).and_then(|exe| {
                if let Some(w) = launch::version_warning(&exe) {
                    notices.push(Notice(w));
                }
                launch::spawn_viewer(&exe)
            }) {
                Ok(addr) => (
                    Some(addr.url.clone()),
                    LiveStatus::Streaming { url: addr.url },
                ),
                Err(e) => {
                    notices.push(Notice(format!("--spawn: {e}")));
                    (None, LiveStatus::Unavailable)
                }
            }
        }
        LiveViewer::Connect(a) => {
            let addr = launch::parse_address(a)?;
            match launch::probe_viewer(&addr.host_port) {
                launch::Probe::Viewer => (
                    Some(addr.url.clone()),
                    LiveStatus::Streaming { url: addr.url },
                ),
                launch::Probe::NotAViewer => {
                    notices.push(Notice(format!(
                        "--connect: something listens at {} but does not answer as a Rerun \
                         viewer (no HTTP/2 reply within {} s); nothing is streamed to it",
                        addr.host_port,
                        launch::PROBE_TIMEOUT.as_secs()
                    )));
                    (None, LiveStatus::Unavailable)
                }
                launch::Probe::Nothing => {
                    notices.push(Notice(format!(
                        "--connect: no Rerun viewer is listening at {} (start one with \
                         `rerun`, which listens on port {})",
                        addr.host_port,
                        launch::DEFAULT_VIEWER_PORT
                    )));
                    (None, LiveStatus::Unavailable)
                }
            }
        }
    };
    if live == LiveStatus::Unavailable {
        if let Some(f) = opts.shown_file.as_ref().or(opts.file.as_ref()) {
            notices.push(Notice(format!(
                "the recording is still written to {}; open it later with `excite view {}`",
                f.display(),
                f.display()
            )));
        } else {
            notices.push(Notice(
                "no recording file was requested, so nothing will be kept".into(),
            ));
        }
    }
    Ok((live_url, live))
}

/// The SDK's sink streaming to the viewer at `url`.
pub(super) fn grpc_sink(url: &str) -> Result<GrpcSink, ViewerError> {
    let uri = url
        .parse()
        .map_err(|e: re_uri::Error| ViewerError::InvalidAddress {
            value: url.to_string(),
            reason: e.to_string(),
        })?;
    Ok(GrpcSink::new(uri))
}
