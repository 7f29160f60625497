//! The film: linear colour plus the depth, normal and step-count AOVs, and
//! their output as PNG (8-bit sRGB) and OpenEXR (32-bit float). Every file
//! is written atomically: to a temporary file beside it, then renamed.

use super::shade::to_srgb8;
use glam::Vec3;
use std::io::Write;
use std::path::{Path, PathBuf};

/// A rendered image and its AOVs, row 0 at the top.
#[derive(Clone, Debug, PartialEq)]
pub struct Film {
    /// Width in pixels.
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
    /// Linear HDR radiance, after exposure, before tone mapping.
    pub color: Vec<Vec3>,
    /// Camera-space depth along the forward axis; +∞ where the ray missed.
    pub depth: Vec<f32>,
    /// World-space unit normal; zero where the ray missed.
    pub normal: Vec<Vec3>,
    /// Sphere-tracing steps of the primary ray.
    pub steps: Vec<u32>,
}

/// An output could not be written.
#[derive(Debug, thiserror::Error)]
#[error("cannot write {path}: {source}")]
pub struct WriteError {
    /// The output path.
    pub path: PathBuf,
    /// The cause.
    #[source]
    pub source: Box<dyn std::error::Error + Send + Sync>,
}

/// Writes `path` atomically: `write` fills a temporary file in the same
/// directory, which then replaces `path` by a rename. On any error the
/// temporary file is removed and an existing `path` is left untouched.
pub fn write_atomic(
    path: &Path,
    write: impl FnOnce(&Path) -> Result<(), Box<dyn std::error::Error + Send + Sync>>,
) -> Result<(), WriteError> {
    let fail = |e: Box<dyn std::error::Error + Send + Sync>| WriteError {
        path: path.to_path_buf(),
        source: e,
    };
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
        _ => PathBuf::from("."),
    };
    if !dir.is_dir() {
        return Err(fail(format!("directory {} does not exist", dir.display()).into()));
    }
    let name = path.file_name().ok_or_else(|| fail("not a file name".into()))?;
    let ext = path
        .extension()
        .map(|e| format!(".{}", e.to_string_lossy()))
        .unwrap_or_default();
    let tmp = dir.join(format!(".{}.{}.tmp{ext}", name.to_string_lossy(), std::process::id()));
    let result = write(&tmp).and_then(|_| {
        std::fs::File::open(&tmp)?.sync_all()?;
        std::fs::rename(&tmp, path)?;
        Ok(())
    });
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result.map_err(fail)
}

/// Writes `bytes` to `path` atomically.
pub fn write_bytes_atomic(path: &Path, bytes: &[u8]) -> Result<(), WriteError> {
    write_atomic(path, |tmp| {
        let mut f = std::fs::File::create(tmp)?;
        f.write_all(bytes)?;
        Ok(())
    })
}

impl Film {
    /// An empty film.
    pub fn new(width: u32, height: u32) -> Film {
        let n = (width * height) as usize;
        Film {
            width,
            height,
            color: vec![Vec3::ZERO; n],
            depth: vec![f32::INFINITY; n],
            normal: vec![Vec3::ZERO; n],
            steps: vec![0; n],
        }
    }

    /// Makes the film `width` × `height`, keeping its memory (and contents)
    /// when that is already its size, else cleared as [`Film::new`].
    pub fn resize(&mut self, width: u32, height: u32) {
        if (self.width, self.height) != (width, height) {
            *self = Film::new(width, height);
        }
    }

    /// The tone-mapped 8-bit sRGB image, RGB interleaved.
    pub fn to_srgb8(&self) -> Vec<u8> {
        self.color.iter().flat_map(|&c| to_srgb8(c)).collect()
    }

    /// The image as an `image` buffer.
    pub fn to_image(&self) -> image::RgbImage {
        image::RgbImage::from_raw(self.width, self.height, self.to_srgb8()).expect("film size")
    }

    /// Writes the tone-mapped image as an 8-bit sRGB PNG, atomically.
    pub fn write_png(&self, path: &Path) -> Result<(), WriteError> {
        let img = self.to_image();
        write_atomic(path, |tmp| Ok(img.save_with_format(tmp, image::ImageFormat::Png)?))
    }

    /// Writes the depth AOV (channel `Z`, 32-bit float) as OpenEXR, atomically.
    pub fn write_depth_exr(&self, path: &Path) -> Result<(), WriteError> {
        self.write_exr1(path, "Z", |i| self.depth[i])
    }

    /// Writes the step-count AOV (channel `Y`, 32-bit float) as OpenEXR, atomically.
    pub fn write_steps_exr(&self, path: &Path) -> Result<(), WriteError> {
        self.write_exr1(path, "Y", |i| self.steps[i] as f32)
    }

    /// Writes the world-space normal AOV (R, G, B = x, y, z) as OpenEXR, atomically.
    pub fn write_normals_exr(&self, path: &Path) -> Result<(), WriteError> {
        use exr::prelude::*;
        let w = self.width as usize;
        write_atomic(path, |tmp| {
            let px = SpecificChannels::rgb(|p: Vec2<usize>| {
                let n = self.normal[p.y() * w + p.x()];
                (n.x, n.y, n.z)
            });
            Image::from_encoded_channels((w, self.height as usize), exr_encoding(), px)
                .write()
                .to_file(tmp)?;
            Ok(())
        })
    }

    fn write_exr1(&self, path: &Path, channel: &str, f: impl Fn(usize) -> f32 + Sync) -> Result<(), WriteError> {
        use exr::prelude::*;
        let w = self.width as usize;
        write_atomic(path, |tmp| {
            let px = SpecificChannels::build()
                .with_channel(channel)
                .with_pixel_fn(|p: Vec2<usize>| (f(p.y() * w + p.x()),));
            Image::from_encoded_channels((w, self.height as usize), exr_encoding(), px)
                .write()
                .to_file(tmp)?;
            Ok(())
        })
    }
}

/// The EXR encoding: exr's fast lossless compression, with the blocks in
/// increasing order so that the same film always gives the same bytes (with
/// `Unspecified`, parallel compression writes them as they finish).
fn exr_encoding() -> exr::prelude::Encoding {
    exr::prelude::Encoding {
        line_order: exr::prelude::LineOrder::Increasing,
        ..exr::prelude::Encoding::FAST_LOSSLESS
    }
}

/// Peak signal-to-noise ratio of two 8-bit images of the same size, in dB
/// (`inf` when they are identical): how the golden-image, GPU and viewer
/// tests state their tolerance.
pub fn psnr(a: &[u8], b: &[u8]) -> f64 {
    assert_eq!(a.len(), b.len(), "images of different sizes");
    let mse = a
        .iter()
        .zip(b)
        .map(|(&x, &y)| (x as f64 - y as f64).powi(2))
        .sum::<f64>()
        / a.len().max(1) as f64;
    if mse == 0.0 {
        f64::INFINITY
    } else {
        10.0 * (255.0f64 * 255.0 / mse).log10()
    }
}

/// Reads a one-channel 32-bit float OpenEXR file (as written by this module):
/// (width, height, values row by row).
pub fn read_exr1(
    path: &Path,
    channel: &str,
) -> Result<(usize, usize, Vec<f32>), Box<dyn std::error::Error + Send + Sync>> {
    use exr::prelude::*;
    let img = read()
        .no_deep_data()
        .largest_resolution_level()
        .specific_channels()
        .required(channel)
        .collect_pixels(
            |res: Vec2<usize>, _| (res.width(), vec![0.0f32; res.area()]),
            |(w, v): &mut (usize, Vec<f32>), p: Vec2<usize>, (x,): (f32,)| v[p.y() * *w + p.x()] = x,
        )
        .first_valid_layer()
        .all_attributes()
        .from_file(path)?;
    let size = img.layer_data.size;
    Ok((size.width(), size.height(), img.layer_data.channel_data.pixels.1))
}
