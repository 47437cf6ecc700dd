//! Cameras through an `ffmpeg` subprocess: video files, RTSP, HTTP MJPEG and V4L2 devices,
//! decoded to raw RGB on a pipe. A reader thread keeps only the newest frame, so a slow
//! control loop always sees the present, never a backlog.

use std::io::{BufRead, BufReader, Read};
use std::process::{Child, Command, Stdio};
use std::sync::{Arc, Condvar, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use super::{Frame, FrameSource};
use crate::render::RgbImage;
use crate::{Error, Result};

/// What kind of source a string names.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum SourceKind {
    /// `/dev/videoN`.
    V4l2(String),
    /// `rtsp://...` (over TCP).
    Rtsp(String),
    /// `http://...` / `https://...` (MJPEG or anything ffmpeg probes).
    Http(String),
    /// A recorded video file, played at its own frame rate.
    File(String),
}

impl SourceKind {
    pub fn parse(source: &str) -> SourceKind {
        if source.starts_with("/dev/video") {
            SourceKind::V4l2(source.into())
        } else if source.starts_with("rtsp://") {
            SourceKind::Rtsp(source.into())
        } else if source.starts_with("http://") || source.starts_with("https://") {
            SourceKind::Http(source.into())
        } else {
            SourceKind::File(source.into())
        }
    }

    /// ffmpeg's input arguments.
    fn input_args(&self) -> Vec<String> {
        let v = |s: &[&str]| s.iter().map(|s| s.to_string()).collect::<Vec<_>>();
        match self {
            SourceKind::V4l2(d) => v(&["-f", "v4l2", "-i", d]),
            SourceKind::Rtsp(u) => v(&["-rtsp_transport", "tcp", "-i", u]),
            SourceKind::Http(u) => v(&["-i", u]),
            SourceKind::File(f) => v(&["-re", "-i", f]),
        }
    }
}

struct Shared {
    latest: Option<Frame>,
    ended: Option<String>,
}

/// Frames from ffmpeg, scaled to `width × height` (the calibration's image size).
pub struct FfmpegSource {
    source: String,
    child: Child,
    shared: Arc<(Mutex<Shared>, Condvar)>,
    reader: Option<JoinHandle<()>>,
    stderr: Arc<Mutex<Vec<String>>>,
    returned: Option<u64>,
    timeout: Duration,
}

impl FfmpegSource {
    /// Starts `ffmpeg` on the source. Errors when ffmpeg is not installed.
    pub fn open(source: &str, width: usize, height: usize) -> Result<Self> {
        let kind = SourceKind::parse(source);
        if let SourceKind::File(f) = &kind {
            if !std::path::Path::new(f).exists() {
                return Err(Error::io(
                    f,
                    std::io::Error::new(std::io::ErrorKind::NotFound, "video file not found"),
                ));
            }
        }
        let cam_err = |message: String| Error::Camera {
            source_name: source.into(),
            message,
        };
        let mut child = Command::new("ffmpeg")
            .args(["-hide_banner", "-loglevel", "error", "-nostdin"])
            .args(kind.input_args())
            .args(["-an", "-vf", &format!("scale={width}:{height}")])
            .args(["-f", "rawvideo", "-pix_fmt", "rgb24", "-"])
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .map_err(|e| {
                cam_err(format!(
                    "cannot start ffmpeg ({e}); install it (Debian: apt-get install ffmpeg)"
                ))
            })?;
        let mut stdout = child.stdout.take().expect("piped");
        let stderr_pipe = child.stderr.take().expect("piped");
        let stderr = Arc::new(Mutex::new(Vec::new()));
        let log = stderr.clone();
        std::thread::spawn(move || {
            for line in BufReader::new(stderr_pipe).lines().map_while(|l| l.ok()) {
                let mut l = log.lock().unwrap_or_else(|p| p.into_inner());
                l.push(line);
                if l.len() > 20 {
                    l.remove(0);
                }
            }
        });
        let shared = Arc::new((
            Mutex::new(Shared {
                latest: None,
                ended: None,
            }),
            Condvar::new(),
        ));
        let sh = shared.clone();
        let started = Instant::now();
        let reader = std::thread::spawn(move || {
            let mut index = 0;
            loop {
                let mut image = RgbImage::new(width, height);
                let result = stdout.read_exact(&mut image.data);
                let (m, cv) = &*sh;
                let mut g = m.lock().unwrap_or_else(|p| p.into_inner());
                match result {
                    Ok(()) => {
                        g.latest = Some(Frame {
                            image,
                            t: started.elapsed().as_secs_f64(),
                            index,
                        });
                        index += 1;
                    }
                    Err(e) => {
                        g.ended = Some(if index == 0 {
                            format!("no frame decoded ({e})")
                        } else {
                            format!("stream ended after {index} frames")
                        });
                        cv.notify_all();
                        return;
                    }
                }
                cv.notify_all();
            }
        });
        Ok(FfmpegSource {
            source: source.into(),
            child,
            shared,
            reader: Some(reader),
            stderr,
            returned: None,
            timeout: Duration::from_secs(5),
        })
    }

    /// How long `next_frame` waits for a new frame before it errors (default 5 s).
    pub fn set_timeout(&mut self, timeout: Duration) {
        self.timeout = timeout;
    }
}

impl FrameSource for FfmpegSource {
    fn describe(&self) -> String {
        format!("ffmpeg {}", self.source)
    }

    fn next_frame(&mut self) -> Result<Option<Frame>> {
        let (m, cv) = &*self.shared;
        let deadline = Instant::now() + self.timeout;
        let mut g = m.lock().unwrap_or_else(|p| p.into_inner());
        loop {
            if let Some(f) = &g.latest {
                if self.returned.is_none_or(|r| f.index > r) {
                    self.returned = Some(f.index);
                    return Ok(Some(f.clone()));
                }
            }
            if let Some(why) = &g.ended {
                if self.returned.is_some() {
                    return Ok(None);
                }
                let log = self
                    .stderr
                    .lock()
                    .unwrap_or_else(|p| p.into_inner())
                    .join("; ");
                return Err(Error::Camera {
                    source_name: self.source.clone(),
                    message: format!("{why}; ffmpeg: {log}"),
                });
            }
            let left = deadline.saturating_duration_since(Instant::now());
            if left.is_zero() {
                return Err(Error::Camera {
                    source_name: self.source.clone(),
                    message: format!("no new frame for {:?}", self.timeout),
                });
            }
            g = cv
                .wait_timeout(g, left)
                .unwrap_or_else(|p| p.into_inner())
                .0;
        }
    }
}

impl Drop for FfmpegSource {
    fn drop(&mut self) {
        self.child.kill().ok();
        self.child.wait().ok();
        if let Some(r) = self.reader.take() {
            r.join().ok();
        }
    }
}

/// Writes frames to a video file through an `ffmpeg` subprocess (raw RGB on its stdin), so a
/// session on hardware can be replayed later with `--camera FILE`.
pub struct FfmpegRecorder {
    path: std::path::PathBuf,
    child: Child,
    width: usize,
    height: usize,
    frames: u64,
}

impl FfmpegRecorder {
    /// Starts encoding `width × height` frames at `fps` into `path` (the container from its
    /// extension; MJPEG in .avi/.mkv is the safest for replay, H.264 in .mp4 the smallest).
    pub fn start(path: &std::path::Path, width: usize, height: usize, fps: f64) -> Result<Self> {
        let err = |message: String| Error::Camera {
            source_name: path.display().to_string(),
            message,
        };
        let codec: &[&str] = match path.extension().and_then(|e| e.to_str()) {
            Some("mp4") => &[
                "-c:v", "libx264", "-preset", "veryfast", "-pix_fmt", "yuv420p",
            ],
            _ => &["-c:v", "mjpeg", "-q:v", "3"],
        };
        let child = Command::new("ffmpeg")
            .args(["-hide_banner", "-loglevel", "error", "-y", "-f", "rawvideo"])
            .args(["-pix_fmt", "rgb24", "-s", &format!("{width}x{height}")])
            .args(["-r", &format!("{fps}"), "-i", "-"])
            .args(codec)
            .arg(path)
            .stdin(Stdio::piped())
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .map_err(|e| err(format!("cannot start ffmpeg ({e})")))?;
        Ok(FfmpegRecorder {
            path: path.to_path_buf(),
            child,
            width,
            height,
            frames: 0,
        })
    }

    /// Appends one frame.
    pub fn push(&mut self, image: &RgbImage) -> Result<()> {
        use std::io::Write;
        if (image.width, image.height) != (self.width, self.height) {
            return Err(Error::Camera {
                source_name: self.path.display().to_string(),
                message: format!(
                    "frame {} x {}, recording {} x {}",
                    image.width, image.height, self.width, self.height
                ),
            });
        }
        let stdin = self.child.stdin.as_mut().expect("piped");
        stdin
            .write_all(&image.data)
            .map_err(|e| Error::io(&self.path, e))?;
        self.frames += 1;
        Ok(())
    }

    /// Closes the stream and waits for ffmpeg; returns the number of frames written.
    pub fn finish(mut self) -> Result<u64> {
        drop(self.child.stdin.take());
        let out = self
            .child
            .wait_with_output()
            .map_err(|e| Error::io(&self.path, e))?;
        if !out.status.success() {
            return Err(Error::Camera {
                source_name: self.path.display().to_string(),
                message: format!("ffmpeg: {}", String::from_utf8_lossy(&out.stderr).trim()),
            });
        }
        Ok(self.frames)
    }
}
