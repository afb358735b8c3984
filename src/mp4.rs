//! H.264 video in an MP4 file: the format LeRobot datasets, slides and papers take.
//!
//! Frames are RGB [`Panel`]s, converted to YUV 4:2:0 and encoded by Cisco's OpenH264
//! (`openh264`, built from source: constrained baseline, so no B-frames and the decode
//! order is the display order), then muxed by the `mp4` crate into one `avc1` track.
//!
//! # Timing
//! The track's time scale is `fps × TICKS_PER_FRAME`, every sample lasts `TICKS_PER_FRAME`
//! ticks, so frame `i` is shown at exactly `i / fps` seconds (LeRobot looks frames up by
//! that time stamp, with a tolerance of 10⁻⁴ s).
//!
//! # Key frames
//! [`Mp4Writer::key_frame`] makes the next frame an IDR picture (an export starts each
//! episode with one), and there is one at least every [`KEY_FRAME_PERIOD_SECS`] so a reader
//! seeking into a long file decodes only a few frames.
//!
//! # Quality
//! Rate control off: every frame is stored (none skipped) at OpenH264's constant base
//! quantiser (26, nudged per frame by its adaptive quantisation). At 160 × 90 a decoded
//! frame differs from its source by a few grey levels on average
//! (`scripts/check_export.py` measures it and fails above its bound).

use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

use openh264::OpenH264API;
use openh264::encoder::{Encoder, EncoderConfig, FrameRate, IntraFramePeriod, RateControlMode};
use openh264::formats::{RgbSliceU8, YUVBuffer};

use crate::video::Panel;

/// Ticks of the track's clock per frame.
pub const TICKS_PER_FRAME: u32 = 1000;
/// The longest run of frames without a key frame, in seconds of video.
pub const KEY_FRAME_PERIOD_SECS: u32 = 2;
/// NAL unit types (H.264 table 7-1).
const NAL_IDR: u8 = 5;
const NAL_SPS: u8 = 7;
const NAL_PPS: u8 = 8;

/// A failure to write an MP4, naming the file.
#[derive(Debug, thiserror::Error)]
pub enum Mp4Error {
    /// The file could not be created or written.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// A frame size H.264 (4:2:0) cannot take, or a frame of another size than the first.
    #[error("{path}: frame {width}x{height}: {reason}")]
    Frame {
        /// The file.
        path: PathBuf,
        /// Frame width, px.
        width: usize,
        /// Frame height, px.
        height: usize,
        /// What is wrong.
        reason: &'static str,
    },
    /// A frame rate that is not a whole positive number of frames a second.
    #[error("{path}: frame rate {fps} Hz: an MP4 export needs a whole number of frames a second")]
    Rate {
        /// The file.
        path: PathBuf,
        /// The rate asked for.
        fps: f64,
    },
    /// The H.264 encoder failed.
    #[error("{path}: H.264 encoder: {source}")]
    Encode {
        /// The file.
        path: PathBuf,
        /// The cause.
        source: openh264::Error,
    },
    /// The MP4 muxer failed.
    #[error("{path}: MP4 muxer: {source}")]
    Mux {
        /// The file.
        path: PathBuf,
        /// The cause.
        source: ::mp4::Error,
    },
}

/// The whole frames a second of `fps`, if it is one (to 10⁻⁶).
#[must_use]
pub fn whole_fps(fps: f64) -> Option<u32> {
    let r = fps.round();
    ((fps - r).abs() < 1e-6 && r >= 1.0 && r <= f64::from(u16::MAX)).then_some(r as u32)
}

/// An MP4 file being written, one [`Panel`] a frame.
pub struct Mp4Writer {
    path: PathBuf,
    encoder: Encoder,
    mux: Option<::mp4::Mp4Writer<BufWriter<File>>>,
    /// The file, until the first frame gives the SPS/PPS the track header needs.
    file: Option<BufWriter<File>>,
    size: (usize, usize),
    yuv: YUVBuffer,
    /// The track's ticks a second (`fps × TICKS_PER_FRAME`).
    timescale: u32,
    frames: u64,
}

impl Mp4Writer {
    /// Creates `path` (and its folder) for frames `width × height` (both even) at `fps`.
    ///
    /// # Errors
    /// [`Mp4Error`] naming the file: odd or empty sizes, a fractional rate, I/O.
    pub fn create(path: &Path, width: usize, height: usize, fps: f64) -> Result<Self, Mp4Error> {
        let frame_err = |reason| Mp4Error::Frame {
            path: path.to_owned(),
            width,
            height,
            reason,
        };
        if width == 0 || height == 0 {
            return Err(frame_err("empty frame"));
        }
        if !width.is_multiple_of(2) || !height.is_multiple_of(2) {
            return Err(frame_err(
                "H.264 4:2:0 needs an even width and height (choose an even camera size)",
            ));
        }
        if width.max(height) > 3840 || width.min(height) > 2160 {
            return Err(frame_err("the H.264 encoder takes at most 3840x2160"));
        }
        let Some(rate) = whole_fps(fps) else {
            return Err(Mp4Error::Rate {
                path: path.to_owned(),
                fps,
            });
        };
        let encode = |source| Mp4Error::Encode {
            path: path.to_owned(),
            source,
        };
        let config = EncoderConfig::new()
            .max_frame_rate(FrameRate::from_hz(rate as f32))
            .rate_control_mode(RateControlMode::Off)
            .skip_frames(false)
            .intra_frame_period(IntraFramePeriod::from_num_frames(
                rate * KEY_FRAME_PERIOD_SECS,
            ))
            .num_threads(1);
        let encoder =
            Encoder::with_api_config(OpenH264API::from_source(), config).map_err(encode)?;
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir).map_err(|source| Mp4Error::Io {
                path: dir.to_owned(),
                source,
            })?;
        }
        let file = File::create(path).map_err(|source| Mp4Error::Io {
            path: path.to_owned(),
            source,
        })?;
        Ok(Self {
            path: path.to_owned(),
            encoder,
            mux: None,
            file: Some(BufWriter::new(file)),
            size: (width, height),
            yuv: YUVBuffer::new(width, height),
            timescale: rate * TICKS_PER_FRAME,
            frames: 0,
        })
    }

    /// Makes the next frame a key frame (an IDR picture a reader can start decoding at).
    pub fn key_frame(&mut self) {
        self.encoder.force_intra_frame();
    }

    /// Frames written so far.
    #[must_use]
    pub const fn frames(&self) -> u64 {
        self.frames
    }

    /// Appends a frame.
    ///
    /// # Errors
    /// [`Mp4Error::Frame`] for a frame of another size, or the encoder's or muxer's error.
    pub fn frame(&mut self, panel: &Panel) -> Result<(), Mp4Error> {
        self.frame_rgb(panel.width, panel.height, &panel.rgb)
    }

    /// Appends a frame given as `height × width × 3` RGB bytes.
    ///
    /// # Errors
    /// As [`Self::frame`].
    pub fn frame_rgb(&mut self, width: usize, height: usize, rgb: &[u8]) -> Result<(), Mp4Error> {
        if (width, height) != self.size || rgb.len() != width * height * 3 {
            return Err(Mp4Error::Frame {
                path: self.path.clone(),
                width,
                height,
                reason: "every frame must have the first frame's size, 3 bytes a pixel",
            });
        }
        self.yuv.read_rgb8(RgbSliceU8::new(rgb, (width, height)));
        let path = &self.path;
        let stream = self
            .encoder
            .encode(&self.yuv)
            .map_err(|source| Mp4Error::Encode {
                path: path.clone(),
                source,
            })?;
        let (mut sps, mut pps) = (None, None);
        let mut sample = Vec::new();
        let mut is_sync = false;
        for l in 0..stream.num_layers() {
            let Some(layer) = stream.layer(l) else {
                continue;
            };
            for n in 0..layer.nal_count() {
                let Some(nal) = layer.nal_unit(n).map(strip_start_code) else {
                    continue;
                };
                let Some(&header) = nal.first() else { continue };
                match header & 0x1f {
                    NAL_SPS => sps = Some(nal.to_vec()),
                    NAL_PPS => pps = Some(nal.to_vec()),
                    kind => {
                        is_sync |= kind == NAL_IDR;
                        // AVCC: each NAL unit after its 4-byte big-endian length
                        sample.extend_from_slice(&(nal.len() as u32).to_be_bytes());
                        sample.extend_from_slice(nal);
                    }
                }
            }
        }
        if sample.is_empty() {
            return Err(Mp4Error::Frame {
                path: self.path.clone(),
                width,
                height,
                reason: "the encoder returned no picture for this frame",
            });
        }
        if self.mux.is_none() {
            let (Some(sps), Some(pps)) = (sps, pps) else {
                return Err(Mp4Error::Frame {
                    path: self.path.clone(),
                    width,
                    height,
                    reason: "the first encoded frame carries no SPS/PPS",
                });
            };
            self.start(&sps, &pps)?;
        }
        let mux_err = |source| Mp4Error::Mux {
            path: self.path.clone(),
            source,
        };
        let Some(mux) = self.mux.as_mut() else {
            unreachable!("started above")
        };
        mux.write_sample(
            1,
            &::mp4::Mp4Sample {
                start_time: self.frames * u64::from(TICKS_PER_FRAME),
                duration: TICKS_PER_FRAME,
                rendering_offset: 0,
                is_sync,
                bytes: ::mp4::Bytes::from(sample),
            },
        )
        .map_err(mux_err)?;
        self.frames += 1;
        Ok(())
    }

    /// Writes the file's header and the track (once the first frame's SPS/PPS are known).
    fn start(&mut self, sps: &[u8], pps: &[u8]) -> Result<(), Mp4Error> {
        let mux_err = |source| Mp4Error::Mux {
            path: self.path.clone(),
            source,
        };
        let Some(file) = self.file.take() else {
            unreachable!("the file is held until the muxer starts")
        };
        let brand = |s: &[u8; 4]| ::mp4::FourCC { value: *s };
        let mut mux = ::mp4::Mp4Writer::write_start(
            file,
            &::mp4::Mp4Config {
                major_brand: brand(b"isom"),
                minor_version: 512,
                compatible_brands: vec![
                    brand(b"isom"),
                    brand(b"iso2"),
                    brand(b"avc1"),
                    brand(b"mp41"),
                ],
                timescale: self.timescale,
            },
        )
        .map_err(mux_err)?;
        let side = |v: usize| u16::try_from(v).unwrap_or(u16::MAX);
        mux.add_track(&::mp4::TrackConfig {
            track_type: ::mp4::TrackType::Video,
            timescale: self.timescale,
            language: "und".to_owned(),
            media_conf: ::mp4::MediaConfig::AvcConfig(::mp4::AvcConfig {
                width: side(self.size.0),
                height: side(self.size.1),
                seq_param_set: sps.to_vec(),
                pic_param_set: pps.to_vec(),
            }),
        })
        .map_err(mux_err)?;
        self.mux = Some(mux);
        Ok(())
    }

    /// Writes the index (`moov`) and closes the file; the number of frames.
    ///
    /// # Errors
    /// [`Mp4Error`] naming the file, also for a video with no frame.
    pub fn finish(mut self) -> Result<u64, Mp4Error> {
        let Some(mut mux) = self.mux.take() else {
            return Err(Mp4Error::Frame {
                path: self.path.clone(),
                width: self.size.0,
                height: self.size.1,
                reason: "no frames",
            });
        };
        mux.write_end().map_err(|source| Mp4Error::Mux {
            path: self.path.clone(),
            source,
        })?;
        let mut file = mux.into_writer();
        std::io::Write::flush(&mut file).map_err(|source| Mp4Error::Io {
            path: self.path.clone(),
            source,
        })?;
        Ok(self.frames)
    }
}

/// A NAL unit without its Annex-B start code (`00 00 01` or `00 00 00 01`).
fn strip_start_code(nal: &[u8]) -> &[u8] {
    nal.strip_prefix(&[0, 0, 0, 1])
        .or_else(|| nal.strip_prefix(&[0, 0, 1]))
        .unwrap_or(nal)
}

/// Writes `frames` (all of one size) as an MP4 at `fps`; the number of frames.
///
/// # Errors
/// [`Mp4Error`] naming the file.
pub fn write_mp4(path: &Path, frames: &[Panel], fps: f64) -> Result<u64, Mp4Error> {
    let Some(first) = frames.first() else {
        return Err(Mp4Error::Frame {
            path: path.to_owned(),
            width: 0,
            height: 0,
            reason: "no frames",
        });
    };
    let mut w = Mp4Writer::create(path, first.width, first.height, fps)?;
    for f in frames {
        w.frame(f)?;
    }
    w.finish()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A frame with a moving square, so the encoder has motion to code.
    fn frame(t: usize, w: usize, h: usize) -> Panel {
        let mut p = Panel::black(w, h);
        for y in 0..h {
            for x in 0..w {
                let i = (y * w + x) * 3;
                let inside = (x + 40 - t * 2) % 40 < 10 && y > h / 4 && y < h / 2;
                p.rgb[i..i + 3].copy_from_slice(&if inside {
                    [230, 200, 40]
                } else {
                    [(x * 255 / w) as u8, 80, (y * 255 / h) as u8]
                });
            }
        }
        p
    }

    #[test]
    fn an_mp4_has_one_sample_a_frame_at_exact_times() {
        let dir = std::env::temp_dir().join(format!("cgp-mp4-{}", std::process::id()));
        let path = dir.join("v.mp4");
        let frames: Vec<Panel> = (0..12).map(|t| frame(t, 64, 48)).collect();
        let mut w = Mp4Writer::create(&path, 64, 48, 10.0).expect("created");
        for (i, f) in frames.iter().enumerate() {
            if i == 5 {
                w.key_frame();
            }
            w.frame(f).expect("frame");
        }
        assert_eq!(w.finish().expect("finished"), 12);
        let file = File::open(&path).expect("written");
        let size = file.metadata().expect("meta").len();
        let mut r =
            ::mp4::Mp4Reader::read_header(std::io::BufReader::new(file), size).expect("mp4");
        let track = r.tracks().get(&1).expect("track 1");
        assert_eq!((track.width(), track.height()), (64, 48));
        assert_eq!(track.timescale(), 10 * TICKS_PER_FRAME);
        assert_eq!(r.sample_count(1).expect("count"), 12);
        for i in 1..=12u32 {
            let s = r.read_sample(1, i).expect("read").expect("sample");
            assert_eq!(s.start_time, u64::from(i - 1) * u64::from(TICKS_PER_FRAME));
            assert_eq!(s.is_sync, i == 1 || i == 6, "sample {i}");
        }
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn odd_sizes_fractional_rates_and_other_sizes_are_refused() {
        let dir = std::env::temp_dir().join(format!("cgp-mp4-bad-{}", std::process::id()));
        let path = dir.join("v.mp4");
        let err = Mp4Writer::create(&path, 33, 20, 10.0).err().expect("odd");
        assert!(
            err.to_string().contains("33x20") && err.to_string().contains("even"),
            "{err}"
        );
        let err = Mp4Writer::create(&path, 32, 20, 12.5).err().expect("rate");
        assert!(err.to_string().contains("12.5 Hz"), "{err}");
        let mut w = Mp4Writer::create(&path, 32, 20, 5.0).expect("created");
        let err = w.frame(&Panel::black(30, 20)).expect_err("size");
        assert!(err.to_string().contains("30x20"), "{err}");
        assert!(
            Mp4Writer::create(&path, 32, 20, 5.0)
                .expect("again")
                .finish()
                .is_err()
        );
        assert!(write_mp4(&path, &[], 5.0).is_err());
        let _ = std::fs::remove_dir_all(&dir);
    }
}
