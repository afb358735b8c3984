//! Rollout videos: frames made of side-by-side RGB panels (the agent view, the wrist view
//! and a tactile panel), written as an animated GIF that drops into a slide or a README.
//!
//! The tactile panel is either a heat map of the DG-5F taxels' normal forces (one cell per
//! taxel, in taxel-index order, row by row; grey = no contact, then dark red through
//! yellow to white at the episode's largest reading) or the four Digit360 images tiled 2 × 2.

use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

/// An RGB image, row-major, 3 bytes a pixel.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Panel {
    /// Width, px.
    pub width: usize,
    /// Height, px.
    pub height: usize,
    /// `height × width × 3` bytes.
    pub rgb: Vec<u8>,
}

impl Panel {
    /// A black panel.
    #[must_use]
    pub fn black(width: usize, height: usize) -> Self {
        Self {
            width,
            height,
            rgb: vec![0; width * height * 3],
        }
    }

    /// Panels side by side, top-aligned, on black, with a `gap_px` black gap.
    #[must_use]
    pub fn hstack(panels: &[Self], gap_px: usize) -> Self {
        let height = panels.iter().map(|p| p.height).max().unwrap_or(0);
        let width =
            panels.iter().map(|p| p.width).sum::<usize>() + gap_px * panels.len().saturating_sub(1);
        let mut out = Self::black(width, height);
        let mut x0 = 0;
        for p in panels {
            for y in 0..p.height {
                let src = &p.rgb[y * p.width * 3..(y + 1) * p.width * 3];
                let at = (y * width + x0) * 3;
                out.rgb[at..at + src.len()].copy_from_slice(src);
            }
            x0 += p.width + gap_px;
        }
        out
    }

    /// This panel scaled by an integer factor (nearest neighbour).
    #[must_use]
    pub fn scaled(&self, factor: usize) -> Self {
        let f = factor.max(1);
        let mut out = Self::black(self.width * f, self.height * f);
        for y in 0..out.height {
            for x in 0..out.width {
                let src = ((y / f) * self.width + x / f) * 3;
                let dst = (y * out.width + x) * 3;
                out.rgb[dst..dst + 3].copy_from_slice(&self.rgb[src..src + 3]);
            }
        }
        out
    }

    /// This panel with a black column and row added where its width or height is odd (an
    /// H.264 frame's sides are even).
    #[must_use]
    pub fn even(&self) -> Self {
        if self.width.is_multiple_of(2) && self.height.is_multiple_of(2) {
            return self.clone();
        }
        let mut out = Self::black(self.width + self.width % 2, self.height + self.height % 2);
        for y in 0..self.height {
            let src = &self.rgb[y * self.width * 3..(y + 1) * self.width * 3];
            out.rgb[y * out.width * 3..y * out.width * 3 + src.len()].copy_from_slice(src);
        }
        out
    }

    /// This panel with a band of `height_px` rows under it, filled with `rgb`, and `text`
    /// written on it in white (the embedded font; the band alone if it does not load).
    #[must_use]
    pub fn with_label(&self, height_px: usize, rgb: [u8; 3], text: &str) -> Self {
        use plotters::prelude::*;
        // the text is drawn on the band alone, so no glyph reaches into the frame
        let mut band = Self::black(self.width, 0).with_band(height_px, rgb);
        if let (Ok(w), Ok(h)) = (u32::try_from(band.width), u32::try_from(band.height))
            && crate::plot::register_font()
        {
            let size = (height_px as f64 * 0.75).max(6.0);
            let root = BitMapBackend::with_buffer(&mut band.rgb, (w, h)).into_drawing_area();
            let style = TextStyle::from(("sans-serif", size).into_font()).color(&WHITE);
            let _ = root.draw_text(text, &style, (4, (height_px / 8) as i32));
            let _ = root.present();
        }
        let mut out = self.clone();
        out.height += height_px;
        out.rgb.extend_from_slice(&band.rgb);
        out
    }

    /// A band of `height_px` rows under the panel, filled with `rgb` (an outcome marker:
    /// green for a success, red for a failure).
    #[must_use]
    pub fn with_band(&self, height_px: usize, rgb: [u8; 3]) -> Self {
        let mut out = self.clone();
        out.height += height_px;
        for _ in 0..self.width * height_px {
            out.rgb.extend_from_slice(&rgb);
        }
        out
    }
}

/// The "hot" colour map on [0, 1]: black → red → yellow → white.
#[must_use]
pub fn hot(v: f32) -> [u8; 3] {
    let v = if v.is_finite() {
        v.clamp(0.0, 1.0)
    } else {
        0.0
    };
    let ch = |x: f32| (x.clamp(0.0, 1.0) * 255.0).round() as u8;
    [ch(3.0 * v), ch(3.0 * v - 1.0), ch(3.0 * v - 2.0)]
}

/// The colour of a taxel without a (compressive) reading.
pub const IDLE_TAXEL: [u8; 3] = [48, 48, 60];
/// Where on the colour map the smallest reading starts.
const MIN_LIT: f32 = 0.15;

/// The taxels' normal forces (`taxels × 3` rows of normal, shear, shear in N) as a heat
/// map `height_px` tall: a near-square grid of cells, one per taxel in index order.
#[must_use]
pub fn taxel_heat_map(forces: &[f32], full_scale_n: f32, height_px: usize) -> Panel {
    let taxels = forces.len() / 3;
    let rows = (taxels as f64).sqrt().ceil().max(1.0) as usize;
    let cols = taxels.div_ceil(rows).max(1);
    let cell = (height_px / rows).max(1);
    let mut out = Panel::black(cols * cell, rows * cell);
    for (i, f) in forces.chunks_exact(3).enumerate() {
        let colour = if f[0] > 0.0 {
            // from a dark red, so that the lightest touch stands out from the idle grey
            hot(MIN_LIT + (1.0 - MIN_LIT) * f[0] / full_scale_n.max(f32::MIN_POSITIVE))
        } else {
            IDLE_TAXEL
        };
        let (r, c) = (i / cols, i % cols);
        for y in r * cell..(r + 1) * cell {
            for x in c * cell..(c + 1) * cell {
                let at = (y * out.width + x) * 3;
                out.rgb[at..at + 3].copy_from_slice(&colour);
            }
        }
    }
    out
}

/// `sensors` square `size × size × 3` images tiled two to a row.
#[must_use]
pub fn tiles(images: &[u8], sensors: usize, size: usize) -> Panel {
    let cols = sensors.min(2).max(1);
    let rows = sensors.div_ceil(cols).max(1);
    let mut out = Panel::black(cols * size, rows * size);
    for (s, img) in images
        .chunks_exact(size * size * 3)
        .take(sensors)
        .enumerate()
    {
        let (r, c) = (s / cols, s % cols);
        for y in 0..size {
            let src = &img[y * size * 3..(y + 1) * size * 3];
            let at = ((r * size + y) * out.width + c * size) * 3;
            out.rgb[at..at + src.len()].copy_from_slice(src);
        }
    }
    out
}

/// Camera views at or below this height are doubled in a video frame.
const DOUBLE_BELOW_PX: usize = 120;
/// Black gap between the panels of a frame, px.
const GAP_PX: usize = 4;
/// Height of the success (green) / failure (red) band under an evaluation frame, px; the
/// outcome is written on it.
const BAND_PX: usize = 16;
/// Frames a second of a trace without two time stamps (the paper's 5 Hz policy rate).
pub const DEFAULT_FPS: f64 = 5.0;
/// The heat map's full scale is the episode's largest normal force, but at least this.
const MIN_FULL_SCALE_N: f32 = 0.5;

/// One episode's streams, as a dataset stores them.
pub struct EpisodeView<'a> {
    /// Steps.
    pub steps: usize,
    /// Per camera, every step's `height × width × 3` image, concatenated.
    pub images: &'a [Vec<u8>],
    /// Camera image height, px.
    pub height: usize,
    /// Camera image width, px.
    pub width: usize,
    /// Every step's tactile row: `taxels × 3` forces (f32) or Digit360 images (u8).
    pub tactile: &'a cgp_data::ArrayData,
    /// For an evaluated episode, its outcome (a green or red band under every frame, with
    /// the outcome written on it); `None` for a demo.
    pub outcome: Option<Outcome<'a>>,
}

/// How an evaluated episode ended.
#[derive(Debug, Clone, Copy)]
pub struct Outcome<'a> {
    /// Whether it succeeded.
    pub success: bool,
    /// Why not (`kind: detail`), for a failure.
    pub failure: Option<&'a str>,
}

impl Outcome<'_> {
    /// The words on the band: `success`, or `failure: kind: detail`.
    #[must_use]
    pub fn label(&self) -> String {
        match (self.success, self.failure) {
            (true, _) => "success".to_owned(),
            (false, Some(why)) => format!("failure: {why}"),
            (false, None) => "failure".to_owned(),
        }
    }
}

/// The frames of an episode: each camera, then the tactile panel, side by side.
///
/// # Errors
/// [`VideoError::Frame`] if a stream's length does not fit `steps`.
pub fn episode_frames(view: &EpisodeView<'_>) -> Result<Vec<Panel>, VideoError> {
    let bad = |reason| VideoError::Frame {
        path: PathBuf::from("(episode)"),
        width: view.width,
        height: view.height,
        reason,
    };
    let image_len = view.height * view.width * 3;
    if view.steps == 0
        || view
            .images
            .iter()
            .any(|i| i.len() != view.steps * image_len)
    {
        return Err(bad("the camera streams do not hold one image a step"));
    }
    let scale = if view.height <= DOUBLE_BELOW_PX { 2 } else { 1 };
    let panel_h = view.height * scale;
    let full_scale_n = match view.tactile {
        cgp_data::ArrayData::F32(f) => f
            .chunks_exact(3)
            .map(|u| u[0])
            .filter(|v| v.is_finite())
            .fold(MIN_FULL_SCALE_N, f32::max),
        _ => MIN_FULL_SCALE_N,
    };
    let mut frames = Vec::with_capacity(view.steps);
    for t in 0..view.steps {
        let mut panels: Vec<Panel> = view
            .images
            .iter()
            .map(|stream| {
                Panel {
                    width: view.width,
                    height: view.height,
                    rgb: stream[t * image_len..(t + 1) * image_len].to_vec(),
                }
                .scaled(scale)
            })
            .collect();
        match view.tactile {
            cgp_data::ArrayData::F32(f) => {
                let row = f.len() / view.steps;
                panels.push(taxel_heat_map(
                    &f[t * row..(t + 1) * row],
                    full_scale_n,
                    panel_h,
                ));
            }
            cgp_data::ArrayData::U8(images) => {
                let row = images.len() / view.steps;
                // four square sensors: side = sqrt(row / 12)
                let side = ((row / 12) as f64).sqrt().round() as usize;
                if side > 0 && 4 * side * side * 3 == row {
                    let t_panel = tiles(&images[t * row..(t + 1) * row], 4, side);
                    let fit = (panel_h / t_panel.height.max(1)).max(1);
                    panels.push(t_panel.scaled(fit));
                }
            }
            _ => {}
        }
        let frame = Panel::hstack(&panels, GAP_PX);
        frames.push(match &view.outcome {
            Some(o) if o.success => frame.with_label(BAND_PX, [30, 150, 60], &o.label()),
            Some(o) => frame.with_label(BAND_PX, [190, 35, 35], &o.label()),
            None => frame,
        });
    }
    Ok(frames)
}

/// Writes an evaluated episode's trace as a video: an MP4 if `path` ends in `.mp4`, a GIF
/// otherwise (success: a green band under every frame, failure: a red one, with the outcome
/// written on it; one frame a policy step, at the rate of the trace's time stamps); the
/// number of frames.
///
/// # Errors
/// [`VideoError`] naming the file.
pub fn write_trace_video(
    trace: &crate::eval::trace::EpisodeTrace,
    path: &Path,
) -> Result<usize, VideoError> {
    let Some(first) = trace.steps.first() else {
        return Err(VideoError::Frame {
            path: path.to_owned(),
            width: 0,
            height: 0,
            reason: "the episode has no steps",
        });
    };
    let (h, w) = (first.camera.height, first.camera.width);
    let per_camera = h * w * 3;
    let cameras = first.images.len() / per_camera.max(1);
    let mut images = vec![Vec::new(); cameras];
    let (mut forces, mut digits) = (Vec::new(), Vec::new());
    for step in &trace.steps {
        for (c, stream) in images.iter_mut().enumerate() {
            if let Some(img) = step.images.get(c * per_camera..(c + 1) * per_camera) {
                stream.extend_from_slice(img);
            }
        }
        match &step.tactile {
            cgp_env::observation::Tactile::Array(f) => forces.extend_from_slice(f),
            cgp_env::observation::Tactile::Images(i) => digits.extend_from_slice(i),
        }
    }
    let tactile = if digits.is_empty() {
        cgp_data::ArrayData::F32(forces)
    } else {
        cgp_data::ArrayData::U8(digits)
    };
    let frames = episode_frames(&EpisodeView {
        steps: trace.steps.len(),
        images: &images,
        height: h,
        width: w,
        tactile: &tactile,
        outcome: Some(Outcome {
            success: trace.success,
            failure: trace.failure.as_deref(),
        }),
    })
    .map_err(|e| match e {
        VideoError::Frame {
            width,
            height,
            reason,
            ..
        } => VideoError::Frame {
            path: path.to_owned(),
            width,
            height,
            reason,
        },
        other => other,
    })?;
    let period_secs = match trace.steps.as_slice() {
        [a, b, ..] => b.time_secs - a.time_secs,
        _ => 0.0,
    };
    let fps = if period_secs > 0.0 {
        1.0 / period_secs
    } else {
        DEFAULT_FPS
    };
    if path
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("mp4"))
    {
        let even: Vec<Panel> = frames.iter().map(Panel::even).collect();
        let n = crate::mp4::write_mp4(path, &even, fps)?;
        return Ok(usize::try_from(n).unwrap_or(usize::MAX));
    }
    write_gif(path, &frames, fps)
}

/// Writes `frames` (all of one size) as an animated GIF shown `fps` frames a second; the
/// number of frames.
///
/// # Errors
/// [`VideoError`] naming the file.
pub fn write_gif(path: &Path, frames: &[Panel], fps: f64) -> Result<usize, VideoError> {
    let Some(first) = frames.first() else {
        return Err(VideoError::Frame {
            path: path.to_owned(),
            width: 0,
            height: 0,
            reason: "no frames",
        });
    };
    let mut gif = GifWriter::create(path, first.width, first.height, fps)?;
    for f in frames {
        gif.frame(f)?;
    }
    Ok(frames.len())
}

/// A failure to write a video, naming the file.
#[derive(Debug, thiserror::Error)]
pub enum VideoError {
    /// The file could not be created or written.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// The MP4 writer failed.
    #[error(transparent)]
    Mp4(#[from] crate::mp4::Mp4Error),
    /// The GIF encoder refused a frame.
    #[error("{path}: {source}")]
    Encode {
        /// The file.
        path: PathBuf,
        /// The cause.
        source: gif::EncodingError,
    },
    /// A frame of another size than the first, or too large for a GIF (65 535 px a side).
    #[error("{path}: frame {width}x{height}: {reason}")]
    Frame {
        /// The file.
        path: PathBuf,
        /// Frame width.
        width: usize,
        /// Frame height.
        height: usize,
        /// What is wrong.
        reason: &'static str,
    },
}

/// An animated GIF being written, one [`Panel`] a frame.
pub struct GifWriter {
    path: PathBuf,
    encoder: gif::Encoder<BufWriter<File>>,
    size: (u16, u16),
    delay_cs: u16,
}

impl GifWriter {
    /// Creates `path` (and its folder) for frames `width × height` shown `fps` a second.
    ///
    /// # Errors
    /// [`VideoError`] naming the file.
    pub fn create(path: &Path, width: usize, height: usize, fps: f64) -> Result<Self, VideoError> {
        let frame_err = |reason| VideoError::Frame {
            path: path.to_owned(),
            width,
            height,
            reason,
        };
        let (Ok(w), Ok(h)) = (u16::try_from(width), u16::try_from(height)) else {
            return Err(frame_err("a GIF side is at most 65535 px"));
        };
        if w == 0 || h == 0 {
            return Err(frame_err("empty frame"));
        }
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir).map_err(|source| VideoError::Io {
                path: dir.to_owned(),
                source,
            })?;
        }
        let file = File::create(path).map_err(|source| VideoError::Io {
            path: path.to_owned(),
            source,
        })?;
        let encode = |source| VideoError::Encode {
            path: path.to_owned(),
            source,
        };
        let mut encoder = gif::Encoder::new(BufWriter::new(file), w, h, &[]).map_err(encode)?;
        encoder.set_repeat(gif::Repeat::Infinite).map_err(encode)?;
        let delay_cs = (100.0 / fps.max(0.1)).round().clamp(1.0, 65535.0) as u16;
        Ok(Self {
            path: path.to_owned(),
            encoder,
            size: (w, h),
            delay_cs,
        })
    }

    /// Appends a frame (its own 256-colour palette, quantised with NeuQuant).
    ///
    /// # Errors
    /// [`VideoError::Frame`] for a frame of another size, or the encoder's error.
    pub fn frame(&mut self, panel: &Panel) -> Result<(), VideoError> {
        if (panel.width, panel.height) != (usize::from(self.size.0), usize::from(self.size.1)) {
            return Err(VideoError::Frame {
                path: self.path.clone(),
                width: panel.width,
                height: panel.height,
                reason: "every frame must have the first frame's size",
            });
        }
        let mut frame = gif::Frame::from_rgb_speed(self.size.0, self.size.1, &panel.rgb, 10);
        frame.delay = self.delay_cs;
        self.encoder
            .write_frame(&frame)
            .map_err(|source| VideoError::Encode {
                path: self.path.clone(),
                source,
            })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn panels_stack_scale_and_map_forces() {
        let a = Panel {
            width: 2,
            height: 1,
            rgb: vec![1, 2, 3, 4, 5, 6],
        };
        let b = Panel::black(1, 2);
        let s = Panel::hstack(&[a.clone(), b], 1);
        assert_eq!((s.width, s.height), (4, 2));
        assert_eq!(&s.rgb[..6], &[1, 2, 3, 4, 5, 6]);
        assert_eq!(&s.rgb[12..], &[0; 12]);
        let e = a.even();
        assert_eq!((e.width, e.height), (2, 2));
        assert_eq!(&e.rgb[..6], &a.rgb[..]);
        assert_eq!(&e.rgb[6..], &[0; 6]);
        let big = a.scaled(2);
        assert_eq!((big.width, big.height), (4, 2));
        assert_eq!(&big.rgb[..12], &[1, 2, 3, 1, 2, 3, 4, 5, 6, 4, 5, 6]);
        assert_eq!(hot(0.0), [0, 0, 0]);
        assert_eq!(hot(1.0), [255, 255, 255]);
        assert_eq!(hot(f32::NAN), [0, 0, 0]);
        // 748 taxels: a 28 × 27 grid; taxel 0 pressed at full scale, a tensile one black
        let mut forces = vec![0.0; 748 * 3];
        forces[0] = 2.0;
        forces[3] = -5.0;
        let map = taxel_heat_map(&forces, 2.0, 84);
        assert_eq!((map.width, map.height), (27 * 3, 28 * 3));
        assert_eq!(&map.rgb[..3], &[255, 255, 255]);
        assert_eq!(&map.rgb[9..12], &IDLE_TAXEL);
        let t = tiles(&[7; 4 * 2 * 2 * 3], 4, 2);
        assert_eq!((t.width, t.height), (4, 4));
        assert!(t.rgb.iter().all(|v| *v == 7));
    }

    #[test]
    fn the_outcome_is_written_on_the_band() {
        let frame = Panel::black(120, 10);
        let red = [190, 35, 35];
        let band = frame.with_band(16, red);
        let label = frame.with_label(16, red, "failure: toppled");
        assert_eq!((label.width, label.height), (120, 26));
        assert!(
            label.rgb[..120 * 10 * 3] == frame.rgb[..],
            "the frame is untouched"
        );
        let differ = label
            .rgb
            .chunks(3)
            .zip(band.rgb.chunks(3))
            .filter(|(a, b)| a != b)
            .count();
        assert!(differ > 40, "{differ} pixels of text");
        let words = |success, failure| Outcome { success, failure }.label();
        assert_eq!(words(true, None), "success");
        assert_eq!(
            words(false, Some("dropped: below the table")),
            "failure: dropped: below the table"
        );
    }

    #[test]
    fn a_gif_is_written_and_a_bad_frame_is_refused() {
        let dir = std::env::temp_dir().join(format!("cgp-video-{}", std::process::id()));
        let path = dir.join("v.gif");
        let mut w = GifWriter::create(&path, 4, 2, 5.0).expect("created");
        w.frame(&Panel::black(4, 2)).expect("frame");
        let err = w.frame(&Panel::black(3, 2)).expect_err("size");
        assert!(err.to_string().contains("3x2"), "{err}");
        drop(w);
        let bytes = std::fs::read(&path).expect("written");
        assert_eq!(&bytes[..6], b"GIF89a");
        assert!(GifWriter::create(&path, 70_000, 2, 5.0).is_err());
        let _ = std::fs::remove_dir_all(&dir);
    }
}
